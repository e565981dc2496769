"""Pitch and yaw from the triple-beam interferometer (seed §5.3, design §3).

The outer beams sit at known distances (baselines) from the centre beam, channel 2. A
rotation θ of the carriage lengthens one outer path relative to the centre by
baseline·θ, so (small angles) pitch = (ch1 − ch2) / pitch_baseline and
yaw = (ch3 − ch2) / yaw_baseline; with readings and baselines in mm that is rad, ×10⁶
gives µrad. Angles are relative to the datum where all channels were zeroed; multiply
by ``beam_sign`` when the readings fall as the axis moves up.

A points table that already carries ``pitch_urad``/``yaw_urad`` (the daemon computes
them) is used as is.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .points import Points


@dataclass(frozen=True, slots=True, eq=False)
class AngleResult:
    """Per point angles and their per-target means (µrad), sorted by target."""

    pitch_urad: np.ndarray | None
    yaw_urad: np.ndarray | None
    targets_mm: np.ndarray
    positions: dict[str, np.ndarray]
    metrics: dict[str, float]


def point_angles(points: Points, pitch_baseline_mm: float | None = None, yaw_baseline_mm: float | None = None,
                 beam_sign: int = 1) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Per point (pitch, yaw) in µrad, or None for an angle the data cannot give."""
    ch1, ch2, ch3 = (points.column(f"ch{k}_mm") for k in (1, 2, 3))
    pitch = points.column("pitch_urad")
    yaw = points.column("yaw_urad")
    if pitch is None and pitch_baseline_mm and ch1 is not None and ch2 is not None:
        pitch = beam_sign * (ch1 - ch2) / pitch_baseline_mm * 1e6
    if yaw is None and yaw_baseline_mm and ch3 is not None and ch2 is not None:
        yaw = beam_sign * (ch3 - ch2) / yaw_baseline_mm * 1e6
    return pitch, yaw


def evaluate_angles(points: Points, pitch_baseline_mm: float | None = None, yaw_baseline_mm: float | None = None,
                    beam_sign: int = 1) -> AngleResult | None:
    """Angles per point and per target (mean over all approaches and per direction);
    ``metrics`` has the span (max − min of the per-target means) as ``pitch_range_urad``
    and ``yaw_range_urad``. None when neither angle can be had."""
    pitch, yaw = point_angles(points, pitch_baseline_mm, yaw_baseline_mm, beam_sign)
    if pitch is None and yaw is None:
        return None
    targets, ti = np.unique(points.target_mm, return_inverse=True)
    ti = ti.reshape(-1)
    m = targets.shape[0]
    positions: dict[str, np.ndarray] = {"target_mm": targets}
    metrics: dict[str, float] = {}
    for name, values in (("pitch", pitch), ("yaw", yaw)):
        if values is None:
            continue
        ok = np.isfinite(values)
        for label, sel in (("", ok), ("_up", ok & points.up), ("_down", ok & ~points.up)):
            n = np.bincount(ti[sel], minlength=m)
            with np.errstate(invalid="ignore", divide="ignore"):
                mean = np.bincount(ti[sel], weights=values[sel], minlength=m) / n
            if label and not sel.any():
                continue
            positions[f"{name}{label}_urad"] = mean
        means = positions[f"{name}_urad"]
        finite = means[np.isfinite(means)]
        if finite.size:
            metrics[f"{name}_range_urad"] = float(np.max(finite) - np.min(finite))
    return AngleResult(pitch, yaw, targets, positions, metrics)
