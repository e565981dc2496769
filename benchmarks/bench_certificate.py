"""The certificate path alone: time per artefact set and the worker's memory per certificate.

The seed's program (its one definition, ``_common.seed_program``) runs once on the
in-process simulator; its journal becomes the Parquet store as in the worker. Then this
process — warmed up as the worker is (``warm_up``) — builds that run's whole artefact set
(``artefacts.build_artefacts``: results, 5 plots, report.html, report.pdf, DCC, manifest)
``--builds`` times, as the worker would for as many runs, and prints

* the time per artefact set (median/min/max, wall and CPU of this process — plot processes'
  CPU is not in it) and where it goes (plots, PDF, DCC, the rest), and
* the resident memory per certificate: the least-squares slope of RSS over the builds
  after the first ``--warm-up`` (issue 16 goal 4: 0 growth per certificate; it was
  +0.26 MB per certificate with a new WeasyPrint ``FontConfiguration`` per document).

    python benchmarks/bench_certificate.py                      # 80 builds, ~1.5 min
    python benchmarks/bench_certificate.py --builds 500         # the goal's 500 certificates
    python benchmarks/bench_certificate.py --plots none         # the soak test's worker (no plots)
    python benchmarks/bench_certificate.py --plot-processes 2   # plots side by side, as `axiscal worker`
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import psutil
from _common import free_port, seed_run_store

#: RSS growth per certificate that counts as flat (MB): noise of the allocator, far below the 0.26 MB it was
FLAT_MB = 0.02


def slope(xs: list[float], ys: list[float]) -> float:
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def phases():
    """Wall and CPU time (this process) per stage of build_artefacts, by wrapping the stage functions
    it calls: ``spent[label]`` wall, ``spent["CPU " + label]`` CPU; a stage's own time (the PDF's
    without the plots it waits for inside)."""
    import axiscal.artefacts.build as build

    spent: dict[str, float] = {}
    # the plots: the time build_artefacts waits for them (start + wait: with plot processes, what is left
    # after drawing them meanwhile); before: draw_plots, before issue 16: render_plots
    plots_fn = next(n for n in ("start_plots", "draw_plots", "render_plots") if hasattr(build, n))
    names = {plots_fn: "plots", "write_pdf": "PDF (WeasyPrint)", "write_dcc": "DCC"}
    targets = [(build, fn, label) for fn, label in names.items()]
    if plots_fn == "start_plots":
        from axiscal.artefacts.plotpool import PendingPlots

        targets.append((PendingPlots, "wait", "plots"))
    stack: list[list[float]] = []
    for owner, fn, label in targets:
        inner = getattr(owner, fn)

        def timed(*a, _inner=inner, _label=label, **k):
            t, c = time.perf_counter(), time.process_time()
            stack.append([0.0, 0.0])  # time of the stages nested in this one (the PDF asks for each plot)
            try:
                return _inner(*a, **k)
            finally:
                dt, dc = time.perf_counter() - t, time.process_time() - c
                inner_t, inner_c = stack.pop()
                spent[_label] = spent.get(_label, 0.0) + dt - inner_t
                spent["CPU " + _label] = spent.get("CPU " + _label, 0.0) + dc - inner_c
                if stack:
                    stack[-1][0] += dt
                    stack[-1][1] += dc

        setattr(owner, fn, timed)
    return spent


def stats(xs: list[float]) -> str:
    return f"median {statistics.median(xs):.3f}  min {min(xs):.3f}  max {max(xs):.3f}"


def main(builds: int, warm: int, plots: str | None, processes: int) -> int:
    from axiscal.artefacts import build_artefacts, parse_plots
    from axiscal.evaluation.report import warm_up

    try:
        from axiscal.artefacts import plotpool
    except ImportError:  # a checkout before issue 16 (the same command measures both)
        plotpool = None
        if processes:
            raise SystemExit("this checkout has no plot processes (artefacts/plotpool.py)") from None

    tmp = Path(tempfile.mkdtemp(prefix="axiscal-bench-cert-"))
    d = asyncio.run(seed_run_store(tmp / "var", free_port()))
    kinds = parse_plots(plots) if plots is not None else None
    spent = phases()
    warm_up()
    pooled = plotpool.start(processes) if plotpool else False  # as `axiscal worker --plot-processes` does at its start
    proc = psutil.Process()
    walls, cpus, rss, per_phase = [], [], [], []
    for i in range(builds):
        spent.clear()
        t, c = time.perf_counter(), time.process_time()
        r = build_artefacts(d, plots=kinds, sw="axiscal benchmark")
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        assert r.error is None, r.error
        per_phase.append(dict(spent))
        gc.collect()
        rss.append(proc.memory_info().rss / 2**20)
    if pooled:
        plotpool.stop()
    after = list(range(warm, builds))
    per_cert = slope([float(i) for i in after], [rss[i] for i in after])
    print(f"seed program 10 × 5 pendulum, {builds} artefact sets of one stored run in one process "
          f"({len(r.plots)} plots, {processes} plot processes), {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}")
    print(f"per artefact set, wall s: {stats(walls)}")
    print(f"per artefact set, CPU s:  {stats(cpus)}")
    for label in ("plots", "PDF (WeasyPrint)", "DCC"):
        xs = [p.get(label, 0.0) for p in per_phase]
        cs = [p.get("CPU " + label, 0.0) for p in per_phase]
        print(f"  {label:<18} wall s: {stats(xs)}   CPU s: {stats(cs)}")
    other = [w - sum(v for k, v in p.items() if not k.startswith("CPU ")) for w, p in zip(walls, per_phase)]
    print(f"  {'the rest':<18} wall s: {stats(other)}  (store read, analysis, data files, HTML, manifest)")
    step = max(1, builds // 10)
    print("RSS MB after n builds: " + " ".join(f"{i + 1}:{rss[i]:.1f}" for i in range(step - 1, builds, step)))
    print(f"RSS: {rss[warm]:.1f} MB after {warm + 1} builds -> {rss[-1]:.1f} MB after {builds}; "
          f"slope {per_cert:+.4f} MB per certificate (flat: <= {FLAT_MB} MB; it was +0.26)")
    return 0 if per_cert <= FLAT_MB else 1


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--builds", type=int, default=80)
    ap.add_argument("--warm-up", type=int, default=20, help="builds left out of the memory slope")
    ap.add_argument("--plots", default=None, help="plot kinds (default: the program's five; none: no plots)")
    ap.add_argument("--plot-processes", type=int, default=0, help="plot processes, as the worker's option (default 0)")
    a = ap.parse_args()
    if a.builds <= a.warm_up + 10:
        ap.error("--builds must exceed --warm-up by more than 10")
    sys.exit(main(a.builds, a.warm_up, a.plots, a.plot_processes))
