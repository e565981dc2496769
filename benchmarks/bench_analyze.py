"""Wall time of ``axiscal analyze`` against a plain polars group-by of the same figures.

Goals: the seed's 10 × 5 table well under 1 s including interpreter start (issue 2);
1 M rows ≤ 1.2× the plain polars lower bound (issue 16); a 10 M-sample legacy export
≤ 10 s (issue 8).

    python benchmarks/bench_analyze.py [--repeat 3] [--samples 10000000] [--legacy-repeat 3] [--keep DIR]

Every timing is a fresh process (interpreter start and imports included) and every
case is run ``--repeat`` times, interleaved with the lower bound: the table shows the
median with min and max, of the wall time and of the CPU time (user + system of the
child and all its threads, from ``os.wait4``: on a shared machine the wall time is mostly
the other processes' load, the CPU time is the work done). The lower bound is ``_polars_bound.py`` (polars and the
standard library only): read the same file, one ``group_by(target, direction)`` for
count, mean and standard deviation of the deviations, the ISO 230-2 figures A, E, M,
R, B from those columns — what any evaluation of the table must do at least, without
the checks ``analyze`` makes (duplicates, plausibility, units) and without its outputs.
Its figures are compared with ``analyze``'s (they must agree), so the bound computes
the same thing. Before timing, the package's bytecode is brought up to date
(``compileall``, as ``pip install`` does): in a checkout with ``PYTHONDONTWRITEBYTECODE``
set or a stale ``__pycache__``, every run recompiled each edited module of ``analyze``'s
path (up to 0.03 s CPU a run) — the interpreter's work, not the program's; the bound's
polars ships compiled. The seed's targets and runs come from the one seed definition
(``_common.seed_program``); the 1 M-row table spreads 1000 targets over the same span.
"""

from __future__ import annotations

import argparse
import compileall
import json
import re
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from _common import seed_program

HERE = Path(__file__).resolve().parent
CMD = [sys.executable, "-c", "from axiscal.clients.cli import main; main()", "analyze"]
BOUND = [sys.executable, str(HERE / "_polars_bound.py")]
FIGURES = ("A", "E", "M", "R", "B")


def compile_package() -> None:
    """The package's ``__pycache__`` up to date, as an installed package has it (not its tests,
    benchmarks or virtual environment)."""
    import importlib.util

    root = Path(importlib.util.find_spec("axiscal.evaluation").origin).resolve().parents[1]  # the package (no __init__)
    compileall.compile_dir(root, quiet=1, rx=re.compile(r"/(\.venv|\.git|tests|benchmarks|node_modules)/"))


def seed_span() -> tuple[float, float, int, int]:
    """(first target, last target, count, runs) of the seed's program."""
    p = seed_program()
    return p.targets.first_mm, p.targets.last_mm, p.targets.count, p.runs


def points_table(path: Path, n_targets: int, n_runs: int, parquet: bool = False) -> int:
    import polars as pl

    first, last, _, _ = seed_span()
    rng = np.random.default_rng(1)
    targets = np.linspace(first, last, n_targets)
    t = np.repeat(targets, 2 * n_runs)
    run = np.tile(np.repeat(np.arange(1, n_runs + 1), 2), n_targets)
    up = np.tile([True, False], n_targets * n_runs)
    dev = 2.0 * np.sin(t / 11.0) + np.where(up, 0.0, 8.0) + rng.normal(0, 0.8, t.size)
    df = pl.DataFrame({"target_mm": t, "run": run, "direction": np.where(up, "up", "down"),
                       "actual_mm": t + dev / 1000.0, "air_temp_c": 20.1 + rng.normal(0, 0.01, t.size)})
    if parquet:
        df.write_parquet(path)
    else:
        df.write_csv(path, float_precision=7)
    return t.size


def legacy_samples(path: Path, n_samples: int) -> int:
    """A 10 kHz legacy export of the seed's pendulum test, dwells stretched until it has ``n_samples`` rows."""
    import polars as pl

    from axiscal.evaluation.legacy import MAGIC, Capture, synthesize_samples

    first, last, count, runs = seed_span()
    rng = np.random.default_rng(2)
    targets = np.linspace(first, last, count).tolist()
    caps = [Capture(x, up, float(rng.normal(0, 1) + (0 if up else 8))) for _ in range(runs) for x in targets
            for up in (True, False)]
    rate = 10_000.0
    dwell = max(1.5, n_samples / rate / len(caps))
    s = synthesize_samples(caps, rate_hz=rate, dwell_s=dwell, velocity_mm_s=200.0, noise_um=0.02, seed=3)
    n = s["time_s"].size  # whole dwells: slightly more than asked
    df = pl.DataFrame({"time_s": s["time_s"][:n], "ch1": s["ch1"][:n], "ch2": s["ch2"][:n], "ch3": s["ch3"][:n],
                       "temperature_c": s["air_temp_c"][:n], "pressure_pa": s["pressure_pa"][:n],
                       "wavelength_nm": s["wavelength_nm"][:n]})
    with open(path, "w") as fh:
        fh.write(f"# {MAGIC} v1\n# unit: mm\n# channel: 2\n")
    with open(path, "a") as fh:
        df.write_csv(fh, float_precision=7)
    return n


class Timed:
    """Wall and CPU times (user + system of the child, all its threads: ``os.wait4``) of one
    command's runs, its last exit status and output."""

    def __init__(self, cmd: list[str]) -> None:
        self.cmd, self.walls, self.cpus, self.code, self.out = cmd, [], [], 0, b""

    def run(self) -> None:
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            t0 = time.perf_counter()
            p = subprocess.Popen(self.cmd, stdout=out, stderr=err)
            _, status, usage = os.wait4(p.pid, 0)
            self.walls.append(time.perf_counter() - t0)
            p.returncode = os.waitstatus_to_exitcode(status)
            self.cpus.append(usage.ru_utime + usage.ru_stime)
            out.seek(0)
            err.seek(0)
            self.code, self.out = p.returncode, out.read()
            if self.code:
                sys.stderr.write(err.read().decode())


def timed(cmds: list[list[str]], repeat: int) -> list[Timed]:
    """Each command ``repeat`` times, interleaved (a, b, a, b, …) so both see the same machine load."""
    runs = [Timed(c) for c in cmds]
    for _ in range(repeat):
        for r in runs:
            r.run()
    return runs


def spread(walls: list[float]) -> str:
    return f"{statistics.median(walls):.2f} ({min(walls):.2f}–{max(walls):.2f})"


def ratio(ours: list[float], theirs: list[float]) -> str:
    """The ratio of the medians."""
    return f"{statistics.median(ours) / statistics.median(theirs):.2f}×"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--keep", type=Path, default=None, help="keep the generated inputs in this directory")
    ap.add_argument("--repeat", type=int, default=3, help="runs per points case (default 3)")
    ap.add_argument("--samples", type=int, default=10_000_000, help="rows of the legacy export (default 10 M)")
    ap.add_argument("--legacy-repeat", type=int, default=3, help="runs of the legacy case (default 3; 0 drops it)")
    args = ap.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="axiscal-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    _, _, count, runs = seed_span()
    compile_package()
    try:
        cases: list[tuple[str, Path, int, int, str, bool]] = []
        p = work / "points-seed.csv"
        cases.append((f"points {count} targets × {runs} runs (seed), CSV", p, points_table(p, count, runs), args.repeat,
                      "< 1 s", False))
        p = work / "points-1M.csv"
        cases.append(("points 1 M rows, CSV", p, points_table(p, 1000, 500), args.repeat, "≤ 1.2× bound", True))
        p = work / "points-1M.parquet"
        cases.append(("points 1 M rows, Parquet", p, points_table(p, 1000, 500, parquet=True), args.repeat,
                      "≤ 1.2× bound", True))
        if args.legacy_repeat > 0:
            p = work / "legacy.csv"
            cases.append((f"legacy time series, {args.samples / 1e6:g} M samples", p, legacy_samples(p, args.samples),
                          args.legacy_repeat, "≤ 10 s", False))
        print(f"seconds of a fresh process, wall and CPU (user + system, all threads): median (min–max) of the runs, "
              f"axiscal and the bound interleaved; load average at start {os.getloadavg()[0]:.1f} on "
              f"{os.cpu_count()} cores\n")
        print("| case | rows | MB | runs | axiscal wall (s) | bound wall (s) | ratio wall | axiscal CPU (s) | "
              "bound CPU (s) | ratio CPU | goal |")
        print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|")
        for name, path, rows, repeat, goal, bound in cases:
            runs = timed([[*CMD, str(path), "--json"], *([[*BOUND, str(path)]] if bound else [])], repeat)
            ours, code, out = runs[0], runs[0].code, runs[0].out
            status = "" if code == 0 else f" (exit {code})"
            cells = ["–"] * 4
            if bound:
                theirs = runs[1]
                cells = [spread(theirs.walls), ratio(ours.walls, theirs.walls), spread(ours.cpus),
                         spread(theirs.cpus), ratio(ours.cpus, theirs.cpus)]
                if code == 0 and theirs.code == 0:
                    mine, its = json.loads(out)["metrics"], json.loads(theirs.out)
                    worst = max(abs(mine[k] - its[k]) for k in FIGURES)
                    if worst > 1e-6:
                        status += f" (figures differ from the bound's by {worst:.2g} µm)"
                b_wall, r_wall, a_cpu, b_cpu, r_cpu = cells
            else:
                b_wall = r_wall = b_cpu = r_cpu = "–"
                a_cpu = spread(ours.cpus)
            print(f"| {name} | {rows} | {path.stat().st_size / 1e6:.1f} | {repeat} | {spread(ours.walls)} | {b_wall} | "
                  f"{r_wall} | {a_cpu} | {b_cpu} | {r_cpu} | {goal}{status} |")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
