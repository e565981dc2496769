"""ISO 230-2:2014 positioning accuracy and repeatability of a linear axis.

With x_ij = P_ij − P_i (µm) for target i, approach j and n approaches per direction:

* x̄↑_i, x̄↓_i: means; x̄_i = (x̄↑_i + x̄↓_i) / 2
* s↑_i, s↓_i: standard deviations with n − 1
* B_i = x̄↑_i − x̄↓_i **signed**; B = max |B_i|; B̄ = mean of the signed B_i
* R↑_i = 4 s↑_i; R_i = max(2 s↑_i + 2 s↓_i + |B_i|, R↑_i, R↓_i); R↑ = max R↑_i; R = max R_i
* E↑ = max x̄↑_i − min x̄↑_i; E = max(x̄↑_i, x̄↓_i) − min(x̄↑_i, x̄↓_i) over **both** directions
* M = max x̄_i − min x̄_i
* A↑ = max(x̄↑_i + 2 s↑_i) − min(x̄↑_i − 2 s↑_i); A likewise over both directions

Two mistakes public implementations make are avoided on purpose: E is the span of all
directional means (not the larger of E↑/E↓, nor a "max of minima"), and R is the
maximum of the bidirectional R_i (not R↑). A unidirectional test (only one direction
in the data) has only that direction's figures: A_up, E_up, R_up (or the _down ones).

Targets are grouped by value (rounded to 1 nm), so rows may come in any order, targets
may be non-uniform or negative, and runs may be numbered in any way; every target needs
at least two approaches in each direction present.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .errors import InputError
from .points import Points, _fmt_mm, as_points

MIN_RUNS = 2


class PositionTable(Mapping[str, np.ndarray]):
    """Per-target statistics as columns (µm unless the name says otherwise), sorted by target."""

    def __init__(self, columns: dict[str, np.ndarray]) -> None:
        self._cols = columns

    def __getitem__(self, key: str) -> np.ndarray:
        return self._cols[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._cols)

    def __len__(self) -> int:
        return len(self._cols)

    @property
    def n_targets(self) -> int:
        return int(self._cols["target_mm"].shape[0])

    def records(self) -> list[dict[str, float | int]]:
        """One plain dict per target, JSON-ready."""
        names = list(self._cols)
        cols = [self._cols[n].tolist() for n in names]
        return [dict(zip(names, row)) for row in zip(*cols)]


@dataclass(frozen=True, slots=True, eq=False)
class IsoResult:
    """Figures of one test. ``metrics`` holds exactly the keys that apply, in µm."""

    metrics: dict[str, float]
    positions: PositionTable
    directions: tuple[str, ...]
    n_points: int
    runs: tuple[int, ...] = field(default=())

    @property
    def bidirectional(self) -> bool:
        return len(self.directions) == 2

    @property
    def targets_mm(self) -> np.ndarray:
        return self.positions["target_mm"]

    def mean_um(self) -> np.ndarray:
        """x̄_i (bidirectional) or the one direction's x̄_i: what a compensation removes."""
        if self.bidirectional:
            return self.positions["mean_um"]
        d = self.directions[0]
        return self.positions[f"mean_{d}_um"]


@dataclass(frozen=True, slots=True)
class _DirStats:
    n: np.ndarray
    mean: np.ndarray
    s: np.ndarray


def _direction_stats(ti: np.ndarray, up: np.ndarray, dev: np.ndarray, m: int) -> dict[str, _DirStats]:
    """Per target and direction: count, mean and standard deviation (n − 1) of the deviations.

    One pass over the rows for both directions, keyed target · 2 + up: ``np.bincount`` adds
    each bin's rows in row order, so every sum is the one of that direction's rows alone
    (issue 16: no copy of each direction's rows; the same numbers bit for bit).
    """
    key = ti * 2
    key += up
    n = np.bincount(key, minlength=2 * m)
    with np.errstate(invalid="ignore", divide="ignore"):
        mean = np.bincount(key, weights=dev, minlength=2 * m) / n
        resid = mean[key]
        np.subtract(dev, resid, out=resid)  # two passes: exact enough to agree with hand sums to 1e-12 µm
        np.multiply(resid, resid, out=resid)
        ss = np.bincount(key, weights=resid, minlength=2 * m)
        s = np.sqrt(ss / (n - 1))
    return {d: _DirStats(n[k::2], mean[k::2], s[k::2]) for d, k in (("up", 1), ("down", 0))}


def distinct_runs(run: np.ndarray) -> np.ndarray:
    """``np.unique(run)`` of integers, by a count when their span is small (no sort of every row)."""
    r0 = int(run.min())
    span = int(run.max()) - r0 + 1
    if span > 4 * run.size + 1024:
        return np.unique(run)
    if 0 <= r0 <= 1024:  # runs counted from 0 or 1: count them as they are, no shifted copy of every row
        return np.flatnonzero(np.bincount(run))
    return np.flatnonzero(np.bincount(run - r0, minlength=span)) + r0


def _check_counts(targets: np.ndarray, n: np.ndarray, direction: str, source: str) -> None:
    short = n < MIN_RUNS
    if short.any():
        i = int(np.argmax(short))
        got = int(n[i])
        what = f"no {direction} approach" if got == 0 else f"{got} {direction} approach"
        raise InputError(
            f"target {_fmt_mm(targets[i])} mm has {what}; ISO 230-2 needs at least {MIN_RUNS} runs per direction",
            source=source,
        )


def evaluate(points: Points | Any) -> IsoResult:
    """Evaluate a points table (anything :func:`axiscal.evaluation.points.as_points` takes)."""
    pts = as_points(points)
    targets, ti = pts.groups()
    m = targets.shape[0]
    dirs = pts.directions
    cols: dict[str, np.ndarray] = {"target_mm": targets}
    both = _direction_stats(ti, pts.up, pts.deviation_um, m)
    stats: dict[str, _DirStats] = {}
    for d in dirs:
        _check_counts(targets, both[d].n, d, pts.source)
        stats[d] = both[d]
    for d in dirs:
        cols[f"n_{d}"] = stats[d].n.astype(np.int64)
    for d in dirs:
        st = stats[d]
        cols[f"mean_{d}_um"] = st.mean
        cols[f"s_{d}_um"] = st.s
        cols[f"R_{d}_um"] = 4.0 * st.s
        cols[f"mean_{d}_plus_2s_um"] = st.mean + 2.0 * st.s
        cols[f"mean_{d}_minus_2s_um"] = st.mean - 2.0 * st.s

    metrics: dict[str, float] = {}
    for d in dirs:
        st = stats[d]
        metrics[f"A_{d}"] = float(np.max(st.mean + 2 * st.s) - np.min(st.mean - 2 * st.s))
        metrics[f"E_{d}"] = float(np.max(st.mean) - np.min(st.mean))
        metrics[f"R_{d}"] = float(np.max(4.0 * st.s))

    if len(dirs) == 2:
        u, dn = stats["up"], stats["down"]
        mean = (u.mean + dn.mean) / 2.0
        b = u.mean - dn.mean
        r = np.maximum(np.maximum(2 * u.s + 2 * dn.s + np.abs(b), 4 * u.s), 4 * dn.s)
        cols["mean_um"] = mean
        cols["B_um"] = b
        cols["R_um"] = r
        upper = np.maximum(np.max(u.mean + 2 * u.s), np.max(dn.mean + 2 * dn.s))
        lower = np.minimum(np.min(u.mean - 2 * u.s), np.min(dn.mean - 2 * dn.s))
        metrics["A"] = float(upper - lower)
        metrics["E"] = float(max(np.max(u.mean), np.max(dn.mean)) - min(np.min(u.mean), np.min(dn.mean)))
        metrics["M"] = float(np.max(mean) - np.min(mean))
        metrics["R"] = float(np.max(r))
        metrics["B"] = float(np.max(np.abs(b)))
        metrics["B_mean"] = float(np.mean(b))

    order = ("A", "A_up", "A_down", "E", "E_up", "E_down", "M", "R", "R_up", "R_down", "B", "B_mean")
    metrics = {k: metrics[k] for k in order if k in metrics}
    runs = tuple(int(r) for r in distinct_runs(pts.run))
    return IsoResult(metrics, PositionTable(cols), dirs, len(pts), runs)
