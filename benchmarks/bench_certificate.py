"""The certificate path alone: time per artefact set and the worker's memory per certificate.

The seed's program (its one definition, ``_common.seed_program``) runs once on the
in-process simulator; its journal becomes the Parquet store as in the worker. Then this
process — warmed up as the worker is (``warm_up``) — builds that run's whole artefact set
(``artefacts.build_artefacts``: results, 5 plots, report.html, report.pdf, DCC, manifest)
``--builds`` times, as the worker would for as many runs, and prints

* the time per artefact set (median/min/max, wall and CPU of this process — plot processes'
  CPU is not in it) and where it goes (plots, PDF, DCC, the rest), and
* the resident memory per certificate (issue 16 goal 4: 0 growth per certificate; it was
  +0.26 MB per certificate with a new WeasyPrint ``FontConfiguration`` per document). After
  each build the process collects (``gc.collect``: a build leaves ~38 000 objects in cycles, which
  the worker leaves to the collector's own schedule — a collection there would add ~0.1 s before
  the PDF is published) and trims as the worker does (glibc ``malloc_trim``:
  :func:`axiscal.worker.pipeline.give_back_memory`), then reads its RSS and glibc's heap in use
  (``mallinfo2().uordblks``; pymalloc's arenas and pyarrow's pool are outside it). The
  verdict is the Theil–Sen slope (the median of the slopes between every pair of builds) of
  RSS over the builds after the first ``--warm-up`` — the builds in which caches fill, left
  out and said so — robust to the steps RSS makes when an arena is mapped or given back;
  the least-squares slope and the median/min/max of the slopes of ``--windows`` equal
  consecutive windows (repeats within the run) are printed beside it, and where the
  anonymous memory sits: glibc's mmapped chunks, the main heap's resident pages (against the
  heap in use: free space a leaked chunk keeps in RAM), pymalloc's arenas and their use.

    python benchmarks/bench_certificate.py                      # 80 builds, ~1.5 min
    python benchmarks/bench_certificate.py --builds 500         # the goal's 500 certificates
    python benchmarks/bench_certificate.py --plots none         # the soak test's worker (no plots)
    python benchmarks/bench_certificate.py --plot-processes 2   # plots side by side, as `axiscal worker`
"""

from __future__ import annotations

import argparse
import asyncio
import ctypes
import gc
import os
import re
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
    """Least-squares slope of ``ys`` over ``xs``."""
    mx, my = statistics.fmean(xs), statistics.fmean(ys)
    return sum((x - mx) * (y - my) for x, y in zip(xs, ys)) / sum((x - mx) ** 2 for x in xs)


def theil_sen(xs: list[float], ys: list[float]) -> float:
    """The median of the slopes between every pair of points (Theil 1950, Sen 1968): a
    step of RSS (an arena mapped, a trim that gives one back) moves it far less than the
    least-squares slope, and a steady growth still shows in full."""
    return statistics.median((ys[j] - ys[i]) / (xs[j] - xs[i])
                             for i in range(len(xs)) for j in range(i + 1, len(xs)) if xs[j] != xs[i])


def window_slopes(xs: list[float], ys: list[float], windows: int) -> list[float]:
    """Least-squares slopes of ``windows`` equal consecutive slices (each a repeat within the run)."""
    n = len(xs) // windows
    return [slope(xs[k * n:(k + 1) * n], ys[k * n:(k + 1) * n]) for k in range(windows) if n >= 3]


class _MallInfo2(ctypes.Structure):
    _fields_ = [(f, ctypes.c_size_t) for f in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]


def heap_in_use_mb() -> float:
    """glibc's heap in use (``mallinfo2().uordblks``, MB), NaN without glibc ≥ 2.33."""
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _MallInfo2
        return libc.mallinfo2().uordblks / 2**20
    except (OSError, AttributeError):
        return float("nan")


_MAPPING = re.compile(r"[0-9a-f]+-[0-9a-f]+ ")


def glibc_parts_mb() -> tuple[float, float]:
    """glibc's (mmapped chunks, main heap resident) in MB: ``mallinfo2().hblkhd`` and the resident
    size of ``[heap]`` in ``/proc/self/smaps`` (the main arena, where this process builds).
    Resident minus in use (:func:`heap_in_use_mb`) is free heap space still in RAM: a chunk a
    build leaves behind pins the page it lands on after the trim, so a few hundred bytes of
    leak per certificate grew RSS by ~9 pages each (benchmarks/NOTES.md, h16rss). NaN where
    unavailable."""
    nan = float("nan")
    try:
        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = _MallInfo2
        mapped = libc.mallinfo2().hblkhd / 2**20
    except (OSError, AttributeError):
        mapped = nan
    resident, in_heap = nan, False
    try:
        with open("/proc/self/smaps", encoding="ascii", errors="replace") as f:
            for line in f:
                if _MAPPING.match(line):  # a mapping's first line; its fields follow
                    in_heap = line.rstrip().endswith("[heap]")
                elif in_heap and line.startswith("Rss:"):
                    resident = float(line.split()[1]) / 1024
                    break
    except OSError:
        pass
    return mapped, resident


def pymalloc_mb() -> tuple[float, float]:
    """pymalloc's (arenas mapped, bytes in allocated blocks) in MB, parsed from
    ``sys._debugmallocstats()`` (CPython's own report, written to the C stderr, caught here);
    NaN where it is missing or says something else. Arenas are mmapped outside glibc's heap."""
    nan = float("nan")
    if not hasattr(sys, "_debugmallocstats"):
        return nan, nan
    sys.stderr.flush()
    with tempfile.TemporaryFile() as out:
        saved = os.dup(2)
        try:
            os.dup2(out.fileno(), 2)
            sys._debugmallocstats()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        out.seek(0)
        text = out.read().decode("ascii", "replace")
    arenas = re.search(r"^(\d+) arenas \* (\d+) bytes/arena", text, re.M)
    used = re.search(r"^# bytes in allocated blocks\s*=\s*([\d,]+)", text, re.M)
    if not (arenas and used):
        return nan, nan
    return int(arenas[1]) * int(arenas[2]) / 2**20, int(used[1].replace(",", "")) / 2**20


def rss_parts_mb() -> tuple[float, float]:
    """(anonymous, file-backed) resident MB (``/proc/self/status`` RssAnon, RssFile); NaN elsewhere."""
    try:
        fields = dict(line.split(":", 1) for line in Path("/proc/self/status").read_text().splitlines() if ":" in line)
        return tuple(float(fields[k].split()[0]) / 1024 for k in ("RssAnon", "RssFile"))  # type: ignore[return-value]
    except (OSError, KeyError, ValueError):
        return float("nan"), float("nan")


def give_back_memory() -> None:
    """What the worker does after each build (``worker/pipeline.py``); a checkout without it: malloc_trim here."""
    try:
        from axiscal.worker.pipeline import give_back_memory as worker_gives_back
    except ImportError:  # before issue 16 goal 4 (the same command measures both)
        try:
            ctypes.CDLL("libc.so.6").malloc_trim(0)
        except (OSError, AttributeError):
            pass
    else:
        worker_gives_back()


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


def stats4(xs: list[float]) -> str:
    return f"median {statistics.median(xs):+.4f}  min {min(xs):+.4f}  max {max(xs):+.4f}" if xs else "(too few builds)"


def main(builds: int, warm: int, plots: str | None, processes: int, windows: int = 4) -> int:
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
    walls, cpus, rss, heap, parts, split, per_phase = [], [], [], [], [], [], []
    for i in range(builds):
        spent.clear()
        t, c = time.perf_counter(), time.process_time()
        r = build_artefacts(d, plots=kinds, sw="axiscal benchmark")
        walls.append(time.perf_counter() - t)
        cpus.append(time.process_time() - c)
        assert r.error is None, r.error
        per_phase.append(dict(spent))
        n_plots = len(r.plots)
        del r  # nothing of the build kept while the memory is read
        gc.collect()
        give_back_memory()
        rss.append(proc.memory_info().rss / 2**20)
        heap.append(heap_in_use_mb())
        parts.append(rss_parts_mb())
        split.append(glibc_parts_mb() + pymalloc_mb())
    if pooled:
        plotpool.stop()
    nth = [float(i) for i in range(warm, builds)]  # the builds the memory slopes are over
    per_cert = theil_sen(nth, rss[warm:])
    print(f"seed program 10 × 5 pendulum, {builds} artefact sets of one stored run in one process "
          f"({n_plots} plots, {processes} plot processes), {os.cpu_count()} cores, "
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
    print(f"RSS: {rss[warm]:.1f} MB after {warm + 1} builds -> {rss[-1]:.1f} MB after {builds}; left out of the slopes: "
          f"builds 1-{warm} (caches filling: --warm-up)")
    ws = window_slopes(nth, rss[warm:], windows)
    hs = window_slopes(nth, heap[warm:], windows)
    print(f"RSS slope MB per certificate, builds {warm + 1}-{builds}: Theil-Sen {per_cert:+.4f}, least squares "
          f"{slope(nth, rss[warm:]):+.4f}; {len(ws)} windows of {len(nth) // windows}: {stats4(ws)}")
    print(f"glibc heap in use: {heap[warm]:.2f} -> {heap[-1]:.2f} MB, Theil-Sen {theil_sen(nth, heap[warm:]):+.4f} MB per "
          f"certificate; windows: {stats4(hs)}")
    anon, files = [p[0] for p in parts[warm:]], [p[1] for p in parts[warm:]]
    print(f"RSS anonymous {anon[0]:.1f} -> {anon[-1]:.1f} MB, Theil-Sen {theil_sen(nth, anon):+.4f}; file-backed "
          f"{files[0]:.1f} -> {files[-1]:.1f} MB, Theil-Sen {theil_sen(nth, files):+.4f} MB per certificate")
    names = ("glibc mmapped chunks", "main heap resident", "pymalloc arenas", "pymalloc in use")
    cols = list(zip(*split[warm:]))
    print("where the anonymous memory is, MB (Theil-Sen KiB per certificate): " + "; ".join(
        f"{name} {col[0]:.2f} -> {col[-1]:.2f} ({theil_sen(nth, list(col)) * 1024:+.2f})" for name, col in zip(names, cols)))
    print(f"verdict: Theil-Sen RSS slope {per_cert:+.4f} MB per certificate (flat: <= {FLAT_MB} MB; it was +0.26)")
    return 0 if per_cert <= FLAT_MB else 1


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--builds", type=int, default=80)
    ap.add_argument("--warm-up", type=int, default=20, help="builds left out of the memory slope")
    ap.add_argument("--plots", default=None, help="plot kinds (default: the program's five; none: no plots)")
    ap.add_argument("--plot-processes", type=int, default=0, help="plot processes, as the worker's option (default 0)")
    ap.add_argument("--windows", type=int, default=4, help="consecutive windows of the memory slope, each a repeat (default 4)")
    a = ap.parse_args()
    if a.builds <= a.warm_up + 10:
        ap.error("--builds must exceed --warm-up by more than 10")
    sys.exit(main(a.builds, a.warm_up, a.plots, a.plot_processes, a.windows))
