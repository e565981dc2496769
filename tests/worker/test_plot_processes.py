"""The plots drawn side by side by the worker's plot processes (artefacts/plotpool, issue 16 goal 3):
the same files as drawn in-process, in the same order, and drawn in-process when the pool breaks."""

from __future__ import annotations

import numpy as np

from axiscal.artefacts import plotpool
from axiscal.evaluation import analyze, make_points
from axiscal.evaluation import plots
from axiscal.evaluation.plots import PLOT_KINDS, render_plots
from axiscal.worker.process import settings_from


def _analysis():
    rng = np.random.default_rng(3)
    targets = np.linspace(0.0, 100.0, 6)
    rows = [(t, r, up) for r in range(1, 4) for up in (True, False) for t in targets]
    t = np.array([r[0] for r in rows])
    up = np.array([r[2] for r in rows])
    dev = 0.05 * t + np.where(up, -2.0, 2.0) + rng.normal(0, 0.3, len(rows))
    extra = {"pitch_urad": np.sin(t / 30) + rng.normal(0, 0.1, len(rows)), "yaw_urad": np.cos(t / 25)}
    return analyze(make_points(t, [r[1] for r in rows], up, dev, extra))


def test_the_plot_processes_draw_the_same_files_and_a_broken_pool_falls_back(tmp_path):
    a = _analysis()
    env = {"time": np.arange(10.0) * 60, "air_temp_c": 20 + np.arange(10) * 0.01, "pressure_pa": np.full(10, 1e5)}
    for name in ("here", "pool", "broken"):
        (tmp_path / name).mkdir()
    here = render_plots(a, tmp_path / "here", PLOT_KINDS, env=env)
    assert plotpool.start(2) and plotpool.running()
    try:
        pids = {p.pid for p in plotpool._pool._processes.values()}
        assert len(pids) == 2
        pooled = plotpool.draw_plots(a, tmp_path / "pool", PLOT_KINDS, env=env)
        assert list(pooled) == list(here) == list(PLOT_KINDS)
        for kind in PLOT_KINDS:
            assert pooled[kind].read_bytes() == here[kind].read_bytes(), kind
        for p in plotpool._pool._processes.values():  # a plot process killed (OOM killer, operator)
            p.kill()
            p.join()
        fallback = plotpool.draw_plots(a, tmp_path / "broken", PLOT_KINDS, env=env)
        assert not plotpool.running()  # dropped; the worker draws in-process from now on
        assert {k: p.read_bytes() for k, p in fallback.items()} == {k: p.read_bytes() for k, p in here.items()}
    finally:
        plotpool.stop()
    assert not plotpool.running()


def test_no_pool_without_processes_and_the_worker_command_passes_its_option(tmp_path):
    assert plotpool.start(0) is False and not plotpool.running()
    assert settings_from(None, data_dir=str(tmp_path))[2].plot_processes == 0  # off unless asked for
    assert settings_from(None, data_dir=str(tmp_path), plot_processes=2)[2].plot_processes == 2


def test_start_plots_names_the_plots_before_drawing_and_the_pool_draws_them(tmp_path, monkeypatch):
    """The certificate can name its figures while the pool draws them; this process draws none."""
    a = _analysis()
    env = {"time": np.arange(10.0) * 60, "air_temp_c": 20 + np.arange(10) * 0.01}
    (tmp_path / "here").mkdir()
    (tmp_path / "pool").mkdir()
    here = render_plots(a, tmp_path / "here", PLOT_KINDS, env=env)
    assert plotpool.start(2)
    try:
        with monkeypatch.context() as m:
            def not_here(*args, **kwargs):
                raise AssertionError("drawn in this process")

            m.setattr(plots._Layout, "png", not_here)  # this process only: the pool's are their own
            job = plotpool.start_plots(a, tmp_path / "pool", PLOT_KINDS, env=env)
            assert job.kinds == list(here)  # known at once: the angles and environment have data, every kind
            assert job.png("plot-runs.png") == here["runs"].read_bytes()  # this one waited for, alone
            made = job.wait()
        assert {k: p.read_bytes() for k, p in made.items()} == {k: p.read_bytes() for k, p in here.items()}
    finally:
        plotpool.stop()
    job = plotpool.start_plots(a, tmp_path / "pool", ["runs", "angles"], env=None)  # no pool: drawn here, on wait
    assert job.kinds == ["runs", "angles"] and list(job.wait()) == ["runs", "angles"]
