"""Wall time of ``axiscal analyze`` (issue 2: 10×5 well under 1 s incl. start, 1 M rows < 5 s;
issue 8: 10 M samples ≤ 10 s). Prints a table; asserts nothing.

    python benchmarks/bench_analyze.py [--keep DIR]

Every case is a fresh ``axiscal analyze --json`` subprocess (interpreter start included),
best of a few runs; the inputs are generated into a temporary directory first.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
CMD = [sys.executable, "-c", "from axiscal.clients.cli import main; main()", "analyze"]


def points_table(path: Path, n_targets: int, n_runs: int, parquet: bool = False) -> int:
    import polars as pl

    rng = np.random.default_rng(1)
    targets = np.linspace(10.0, 163.0, n_targets)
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
    """A 10 kHz legacy export of a pendulum test, tiled until it has ``n_samples`` rows."""
    import polars as pl

    sys.path.insert(0, str(HERE.parent.parent))
    from axiscal.evaluation.legacy import MAGIC, Capture, synthesize_samples

    rng = np.random.default_rng(2)
    targets = [10.0 + 17.0 * i for i in range(10)]
    runs = 5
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


def timed(args: list[str], repeat: int) -> tuple[float, int]:
    best = float("inf")
    code = 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        p = subprocess.run([*CMD, *args], capture_output=True)
        best = min(best, time.perf_counter() - t0)
        code = p.returncode
        if code:
            sys.stderr.write(p.stderr.decode())
    return best, code


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--keep", type=Path, default=None, help="keep the generated inputs in this directory")
    ap.add_argument("--samples", type=int, default=10_000_000)
    args = ap.parse_args()
    work = args.keep or Path(tempfile.mkdtemp(prefix="axiscal-bench-"))
    work.mkdir(parents=True, exist_ok=True)
    cases: list[tuple[str, Path, int, list[str], int, str]] = []
    try:
        p = work / "points-10x5.csv"
        cases.append(("points 10 targets × 5 runs, CSV", p, points_table(p, 10, 5), [], 5, "< 1 s"))
        p = work / "points-1M.csv"
        cases.append(("points 1 M rows, CSV", p, points_table(p, 1000, 500), [], 2, "< 5 s"))
        p = work / "points-1M.parquet"
        cases.append(("points 1 M rows, Parquet", p, points_table(p, 1000, 500, parquet=True), [], 2, "< 5 s"))
        p = work / "legacy-10M.csv"
        cases.append((f"legacy time series, {args.samples / 1e6:g} M samples", p, legacy_samples(p, args.samples),
                      [], 1, "≤ 10 s"))
        print(f"{'case':<40}{'rows':>12}{'size MB':>10}{'wall s':>9}  goal")
        for name, path, rows, extra, repeat, goal in cases:
            wall, code = timed([str(path), "--json", *extra], repeat)
            status = "" if code == 0 else f"  (exit {code})"
            print(f"{name:<40}{rows:>12}{path.stat().st_size / 1e6:>10.1f}{wall:>9.2f}  {goal}{status}")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
