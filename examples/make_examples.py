"""Regenerate the example inputs of ``examples/`` (deterministic: same bytes every time).

    python examples/make_examples.py

* ``points-10x5.csv`` / ``points-10x5.parquet`` — a pendulum test of the seed's axis
  (targets 10, 27, … 163 mm, 5 runs) with errors of the size of the seed's appendix B:
  E ≈ 20 µm, a negative mean reversal ≈ −8 µm, repeatability of a few µm; channels
  ch1..ch3 (25 mm baselines) and environment columns so angles and the environment
  summary are exercised.
* ``points-unidirectional.csv`` — the same axis measured upward only.
* ``legacy-pendulum-6x3.csv`` — a legacy time-series export (µm, datum at 10 mm,
  targets inferred) of a 6-target × 3-run pendulum test at 10 Hz.
* ``legacy-linear-5x2.csv`` — a linear test in mm with the targets in the header.
"""

from __future__ import annotations

import csv
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TARGETS = [10.0 + 17.0 * i for i in range(10)]
BASELINE_MM = 25.0


def axis_error_um(x: float, up: bool) -> float:
    """Mean deviation of the example axis: pitch error + scale + a reversal that grows."""
    e_up = 2.2 * math.sin(2 * math.pi * (x - 10) / 68.0) + 0.025 * (x - 10)
    reversal = -8.0 - 0.065 * (x - 86.5)  # B_i = up − down, mean −8 µm
    return e_up if up else e_up - reversal


def pitch_urad(x: float) -> float:
    return 14.0 * math.sin(x / 41.0) - 4.0


def yaw_urad(x: float) -> float:
    return 6.0 * math.cos(x / 29.0)


def points_rows(directions: tuple[bool, ...] = (True, False), seed: int = 230) -> list[dict[str, object]]:
    rng = np.random.default_rng(seed)
    rows: list[dict[str, object]] = []
    t = 0.0
    for run in range(1, 6):
        for x in TARGETS:
            for up in directions:
                dev = axis_error_um(x, up) + rng.normal(0.0, 0.75)
                actual = x + dev / 1000.0
                p = pitch_urad(x) + rng.normal(0, 0.3)
                y = yaw_urad(x) + rng.normal(0, 0.3)
                t += 9.0
                rows.append({
                    "time_s": f"{t:.1f}",
                    "target_mm": f"{x:g}",
                    "run": run,
                    "direction": "up" if up else "down",
                    "actual_mm": f"{actual:.7f}",
                    "ch1_mm": f"{actual + p * 1e-6 * BASELINE_MM:.7f}",
                    "ch2_mm": f"{actual:.7f}",
                    "ch3_mm": f"{actual + y * 1e-6 * BASELINE_MM:.7f}",
                    "air_temp_c": f"{21.13 + 0.01 * t / 4500 + rng.normal(0, 0.001):.4f}",
                    "pressure_pa": f"{98605 + 7 * math.sin(t / 900) ** 2:.1f}",
                    "material_temp_c": f"{20.40 + 0.02 * t / 4500:.3f}",
                })
    return rows


def write_csv(path: Path, rows: list[dict[str, object]]) -> None:
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]), lineterminator="\n")
        w.writeheader()
        w.writerows(rows)


def write_parquet(path: Path, rows: list[dict[str, object]]) -> None:
    import pyarrow as pa
    import pyarrow.parquet as pq

    cols = {k: [r[k] for r in rows] for k in rows[0]}
    table = pa.table({
        k: (pa.array(v, pa.string()) if k == "direction" else pa.array([float(x) for x in v]) if k != "run"
            else pa.array([int(x) for x in v])) for k, v in cols.items()  # type: ignore[arg-type]
    })
    pq.write_table(table, path, compression="zstd")


def legacy_examples() -> None:
    sys.path.insert(0, str(HERE.parent.parent))
    from axiscal.evaluation.legacy import Capture, synthesize_samples, write_legacy

    rng = np.random.default_rng(3441)
    targets = [10.0, 40.0, 70.0, 100.0, 130.0, 160.0]
    caps = []
    for _run in range(3):
        for x in targets:  # pendulum: up to x, then back down onto x from above
            for up in (True, False):
                caps.append(Capture(x, up, axis_error_um(x, up) + rng.normal(0, 0.6), pitch_urad(x), yaw_urad(x)))
    samples = synthesize_samples(caps, rate_hz=10.0, dwell_s=4.0, seed=1)
    datum = 10.0
    for ch in ("ch1", "ch2", "ch3"):
        samples[ch] = samples[ch] - datum
    write_legacy(HERE / "legacy-pendulum-6x3.csv", samples,
                 {"sequence": "pendulum", "channel": 2, "beam_sign": 1, "datum_mm": datum,
                  "target_resolution_mm": 1, "pitch_baseline_mm": BASELINE_MM, "yaw_baseline_mm": BASELINE_MM},
                 unit="um")

    targets = [10.0, 48.0, 86.0, 124.0, 163.0]
    caps = []
    for _run in range(2):
        for up in (True, False):
            for x in (targets if up else targets[::-1]):
                caps.append(Capture(x, up, axis_error_um(x, up) + rng.normal(0, 0.6)))
    samples = synthesize_samples(caps, rate_hz=10.0, dwell_s=3.0, seed=2)
    write_legacy(HERE / "legacy-linear-5x2.csv", samples,
                 {"sequence": "linear", "channel": 2, "datum_mm": 0,
                  "targets_mm": ",".join(f"{x:g}" for x in targets)}, unit="mm")


def main() -> None:
    rows = points_rows()
    write_csv(HERE / "points-10x5.csv", rows)
    write_parquet(HERE / "points-10x5.parquet", rows)
    write_csv(HERE / "points-unidirectional.csv", points_rows(directions=(True,), seed=231))
    legacy_examples()
    for p in sorted(HERE.glob("points-*")) + sorted(HERE.glob("legacy-*")):
        print(f"{p.name}: {p.stat().st_size} bytes")


if __name__ == "__main__":
    main()
