"""The plots' figures are kept between certificates of the same layout (issue 16 goal 3): no state
leaks from one run's plot into the next, a kept figure draws the same bytes as a new one, the labels
need no mathtext, and the PNG encoder writes what a PNG reader reads back."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from axiscal.evaluation import analyze, make_points
from axiscal.evaluation import plots
from axiscal.evaluation.plots import DPI, PLOT_KINDS, encode_png, plot_png


def _analysis(seed: int, runs: int = 4, bidirectional: bool = True, slope: float = 0.08):
    rng = np.random.default_rng(seed)
    targets = np.linspace(0.0, 100.0, 8)
    rows = [(t, r, up) for r in range(1, runs + 1) for up in ((True, False) if bidirectional else (True,))
            for t in targets]
    t = np.array([r[0] for r in rows])
    up = np.array([r[2] for r in rows])
    dev = slope * t + np.where(up, -3.0, 3.0) + rng.normal(0, 0.4, len(rows))
    extra = {"pitch_urad": 10 * np.sin(t / 30) + rng.normal(0, 0.2, len(rows)),
             "yaw_urad": -5 * np.cos(t / 25) + rng.normal(0, 0.2, len(rows))}
    return analyze(make_points(t, [r[1] for r in rows], up, dev, extra))


def _env(seed: int, n: int = 20):
    rng = np.random.default_rng(seed)
    return {"time": np.arange(float(n)) * 60, "air_temp_c": 20 + rng.normal(0, 0.01, n),
            "material_temp_c": 20.2 + rng.normal(0, 0.01, n), "pressure_pa": 1e5 + rng.normal(0, 30, n)}


def _all(a, env) -> dict[str, bytes]:
    return {k: plot_png(k, a, env=env) for k in PLOT_KINDS}


def test_a_kept_figure_leaks_nothing_from_the_run_before_and_equals_a_new_one():
    plots._layouts.clear()
    a, b = _analysis(1), _analysis(2, slope=-0.3)  # the same layout (4 runs, both directions), other data
    ea, eb = _env(1), _env(2, n=35)
    first = _all(a, ea)
    other = _all(b, eb)
    again = _all(a, ea)
    assert again == first
    assert all(other[k] != first[k] for k in PLOT_KINDS)
    assert len(plots._layouts) == len(PLOT_KINDS)  # B drew into A's figures
    assert {k: plot_png(k, b, env=eb, reuse=False) for k in PLOT_KINDS} == other  # as a new figure draws it


def test_another_layout_gets_its_own_figure_and_the_first_is_still_right():
    plots._layouts.clear()
    a = _analysis(3)
    first = _all(a, _env(3))
    one_way = _analysis(4, runs=3, bidirectional=False)
    env = {"time": np.arange(5.0) * 60, "air_temp_c": np.full(5, 20.0)}  # no pressure: no right axis
    kinds = ("bidirectional", "runs", "environment")  # their layouts change most
    assert {k: plot_png(k, one_way, env=env) for k in kinds} == {k: plot_png(k, one_way, env=env, reuse=False) for k in kinds}
    assert len(plots._layouts) == len(PLOT_KINDS) + len(kinds)
    assert _all(a, _env(3)) == first


def test_the_labels_are_plain_text_not_mathtext(monkeypatch):
    from matplotlib import mathtext

    def refuse(*args, **kwargs):
        raise AssertionError("mathtext parsed")

    monkeypatch.setattr(mathtext.MathTextParser, "parse", refuse)
    plots._layouts.clear()
    made = _all(_analysis(5), _env(5))
    assert all(made.values())


def test_the_png_encoder_round_trips_with_its_dpi():
    rgb = np.random.default_rng(0).integers(0, 256, (7, 11, 3), dtype=np.uint8)
    data = encode_png(rgb)
    with Image.open(io.BytesIO(data)) as im:
        assert im.mode == "RGB" and im.size == (11, 7)
        assert np.array_equal(np.asarray(im), rgb)
        assert im.info["dpi"] == pytest.approx((DPI, DPI), abs=0.01)
    assert encode_png(rgb) == data


def test_the_kept_figures_are_bounded(monkeypatch):
    plots._layouts.clear()
    for runs in range(2, 5):  # each a new layout of the runs plot
        plot_png("runs", _analysis(runs, runs=runs))
    assert len(plots._layouts) == 3
    monkeypatch.setattr(plots, "_KEEP", 2)
    plot_png("runs", _analysis(2, runs=2))  # the least recently used (3 runs) goes
    assert [key[0] for kind, key in plots._layouts] == [(1, 2, 3, 4), (1, 2)]


def test_a_text_drawn_from_kept_glyphs_is_the_text_drawn_anew():
    from axiscal.evaluation import plottext

    a, env = _analysis(6), _env(6)
    plottext._texts.clear()
    drawn = {k: plot_png(k, a, env=env, reuse=False) for k in ("bidirectional", "environment")}  # every text new
    assert len(plottext._texts) > 20
    kept = dict(plottext._texts)
    again = {k: plot_png(k, a, env=env, reuse=False) for k in ("bidirectional", "environment")}  # every text replayed
    assert again == drawn and plottext._texts.keys() == kept.keys()


def test_the_legends_put_back_from_the_first_draw_are_the_legends_drawn_anew():
    """Legends are drawn once per layout and their pixels restored: nothing else may draw there."""
    plots._layouts.clear()
    for a, env in ((_analysis(7), _env(7)), (_analysis(9, runs=3, bidirectional=False), {
            "time": np.arange(6.0) * 60, "air_temp_c": np.full(6, 20.0)})):
        for k in PLOT_KINDS:
            assert plot_png(k, a, env=env) == plot_png(k, a, env=env, reuse=False, static=False), k
