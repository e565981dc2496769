"""Refuse a points table whose numbers cannot be a measurement of the stated targets.

ISO 230-2 evaluates x_ij = P_ij − P_i (actual − target, µm); that only means something
when P_ij is the axis reading in mm at target P_i. Checks, in this order (each an
:class:`InputError`: one line, the reason and the fix):

1. **unit**: the readings grow ~1000× (or ~1/1000×) as fast as the targets — µm (or m)
   in an ``_mm`` column;
2. **stuck axis**: the readings do not follow the targets (slope of reading over target
   below 0.5) — the axis did not move, or the column is not the axis reading;
3. **sign**: the readings fall as the targets rise (slope ≈ −1) — the reading's sign is
   reversed;
4. **bound**: no |deviation| above ``max_deviation_um`` (default 1 mm, ``--max-deviation``);
   a row far beyond it at ~1000× its target is named as mixed units.

The slope is the median of the slopes between neighbouring targets' median readings,
so a few bad rows cannot hide (or fake) a unit or a stuck axis.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .errors import InputError
from .points import Points, distinct_index


def _row(i: int) -> str:
    return f"row {i + 1}"


def reading_slope(target_mm: np.ndarray, actual_mm: np.ndarray,
                  groups: tuple[np.ndarray, np.ndarray] | None = None) -> float | None:
    """Median slope d(actual)/d(target) between neighbouring targets (None: one target only).

    ``groups`` is ``(distinct targets, each row's index)`` when known (``Points.groups()``):
    then no sort of the targets is needed (issue 16).
    """
    uniq, index = groups if groups is not None else distinct_index(target_mm)
    if uniq.size < 2:
        return None
    counts = np.bincount(index, minlength=uniq.size)
    if (counts == counts[0]).all():  # as many readings at every target (a whole test): one median per row
        # the rows grouped by target: a stable sort of small integers is a radix sort; a median
        # does not depend on the order inside its group
        order = np.argsort(index.astype(np.int16 if uniq.size < 2**15 else np.int32), kind="stable")
        med = row_medians(actual_mm[order].reshape(uniq.size, int(counts[0])), overwrite=True)
    else:
        med = group_medians(index, actual_mm, uniq.size)
    return float(median(np.diff(med) / np.diff(uniq)))


def group_medians(group: np.ndarray, values: np.ndarray, n_groups: int) -> np.ndarray:
    """``np.median(values[group == k])`` for every k at once (one sort, not one pass per group).

    The same numbers as ``np.median``: the middle value, or the mean of the two middle
    values of an even count. Every group must be non-empty; NaN sorts last (NaN-free input).
    """
    order = np.lexsort((values, group))
    ordered = values[order]
    counts = np.bincount(group, minlength=n_groups)
    starts = np.cumsum(counts) - counts
    lo, hi = ordered[starts + (counts - 1) // 2], ordered[starts + counts // 2]
    return np.where(counts % 2 == 1, lo, (lo + hi) / 2.0)


def row_medians(a: np.ndarray, *, overwrite: bool = False) -> np.ndarray:
    """``np.median(a, axis=1)`` of a NaN-free 2-D array, without ``np.median``'s import of
    ``numpy.ma`` (for its NaN check): the middle value, or the mean of the two middle ones.

    ``overwrite``: ``a`` is the caller's scratch copy and may be reordered in place (as
    ``np.median``'s ``overwrite_input``): ``np.partition`` is a copy, then this same in-place
    partition, so the medians are the same numbers (issue 16: one million-row copy less).
    """
    c = a.shape[1]
    k = c // 2
    part = a if overwrite else a.copy()
    if c % 2:
        part.partition(k, axis=1)
        return part[:, k]
    part.partition([k - 1, k], axis=1)
    return (part[:, k - 1] + part[:, k]) / 2.0


def median(x: np.ndarray) -> float:
    """``np.median`` of a 1-D array (NaN if it holds one), the same number, without numpy.ma."""
    if x.size == 0 or np.isnan(x).any():
        return math.nan
    return float(row_medians(x.reshape(1, -1))[0])


def check_points(pts: Points, *, max_deviation_um: float, where: Callable[[int], str] = _row,
                 from_actual: bool = True, reading: str | None = None) -> None:
    """Raise :class:`InputError` for the first implausible thing in ``pts`` (see the module docstring).

    ``reading`` names the column the readings came from (default ``actual_mm`` or
    ``deviation_um`` after ``from_actual``).
    """
    col = reading or ("actual_mm" if from_actual else "deviation_um")
    target, actual, dev = pts.target_mm, pts.actual_mm, pts.deviation_um
    slope = reading_slope(target, actual, pts.groups())
    span_t = float(np.ptp(target))
    if slope is not None:
        if 300 < abs(slope) < 3000:
            raise InputError(f"'{col}' grows {slope:.0f}× as fast as target_mm: readings in µm? convert them to mm "
                             f"(or give deviations in a deviation_um column)", source=pts.source)
        if 1 / 3000 < abs(slope) < 1 / 300 and from_actual:
            raise InputError(f"'{col}' grows only 1/{1 / abs(slope):.0f} as fast as target_mm: targets in µm or readings "
                             f"in m? give both in mm", source=pts.source)
        if -1.5 < slope < -0.5:
            raise InputError(f"the readings fall as the targets rise (slope {slope:.3f} over {span_t:g} mm): the "
                             f"reading's sign is reversed: give --beam-sign -1 (a legacy export: '# beam_sign: -1')",
                             source=pts.source)
        if abs(slope) < 0.5:
            raise InputError(f"the readings do not follow the targets: they span {float(np.ptp(actual)):.4g} mm "
                             f"while the targets span {span_t:g} mm (slope {slope:.3f}); the axis did not move "
                             f"(stuck axis) or '{col}' is not the axis reading", source=pts.source)
    if not max_deviation_um > 0:
        raise InputError(f"the deviation bound must be positive, got {max_deviation_um:g} µm")
    over = dev > max_deviation_um  # |dev| > bound of finite deviations, without an |dev| copy of every row
    over |= dev < -max_deviation_um
    if over.any():
        i = int(np.argmax(over))
        hint = ""
        t = float(target[i])
        if from_actual and t != 0 and 300 < abs(float(actual[i]) / t) < 3000:
            ratio = np.abs(actual / np.where(target == 0, np.nan, target))
            if np.all((ratio > 300) & (ratio < 3000) | (target == 0)):
                hint = f"; its reading {float(actual[i]):g} is ~1000× its target {t:g} mm, like every row: readings in µm?"
            else:
                hint = (f"; its reading {float(actual[i]):g} is ~1000× its target {t:g} mm, the other rows are in mm: "
                        f"mixed units")
        bound = f"{max_deviation_um / 1000:g} mm" if max_deviation_um >= 1000 else f"{max_deviation_um:g} µm"
        raise InputError(
            f"{where(i)}: deviation {float(dev[i]):.1f} µm (actual − target at {t:g} mm) exceeds the plausibility "
            f"bound of {bound}{hint}; check target, unit and column, or raise the bound with --max-deviation",
            source=pts.source)
