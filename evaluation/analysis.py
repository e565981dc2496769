"""One call from a points table (or legacy export) to every figure the cell reports.

The CLI's ``axiscal analyze`` and the analysis worker both go through :func:`analyze`,
so a figure on screen, in ``results.json`` and on the certificate is the same number.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Any

from .angles import AngleResult, evaluate_angles
from .compensation import CompensationTable, compensation_table
from .environment import summarize_environment
from .iso230_2 import IsoResult, evaluate
from .legacy import LegacyImport, LegacyOptions, is_legacy_file, read_legacy
from .points import Points, as_points
from .thermal import correct_to_reference
from .vdi3441 import VdiResult, evaluate_vdi3441


@dataclass(frozen=True, slots=True)
class AnalysisOptions:
    """Everything that changes the numbers, recorded in data.json so a result can be redone.

    ``expansion_ppm_per_k`` switches the material correction to ``reference_c`` on (the
    table then needs ``material_temp_c``); ``datum_mm`` is where the interferometer was
    zeroed (the fixed point of that correction); baselines give pitch/yaw from ch1..ch3.
    """

    reference_c: float = 20.0
    expansion_ppm_per_k: float | None = None
    datum_mm: float = 0.0
    pitch_baseline_mm: float | None = None
    yaw_baseline_mm: float | None = None
    beam_sign: int = 1
    directional_compensation: bool = False
    zero_at_mm: float | None = None


@dataclass(frozen=True, slots=True, eq=False)
class Analysis:
    points: Points
    iso: IsoResult
    vdi: VdiResult
    compensation: CompensationTable
    environment: dict[str, float]
    angles: AngleResult | None
    options: AnalysisOptions
    raw_points: Points
    legacy: LegacyImport | None = None
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)


def load_input(path: str | os.PathLike[str], *, legacy: bool | None = None,
               legacy_options: LegacyOptions | None = None) -> tuple[Points, LegacyImport | None]:
    """Points from a file; ``legacy=None`` detects a legacy time-series export by its header."""
    if legacy is None:
        legacy = is_legacy_file(path)
    if legacy:
        imp = read_legacy(path, legacy_options)
        return imp.points, imp
    return as_points(path), None


def analyze(data: Any, options: AnalysisOptions | None = None, *, legacy: LegacyImport | None = None) -> Analysis:
    """Evaluate ``data`` (a path, :class:`Points` or a table) with ``options``."""
    opts = options or AnalysisOptions()
    if isinstance(data, (str, os.PathLike)) and legacy is None:
        raw, legacy = load_input(data)
    else:
        raw = as_points(data)
    if legacy is not None:
        lo = legacy.options
        opts = _fill(opts, pitch_baseline_mm=lo.pitch_baseline_mm, yaw_baseline_mm=lo.yaw_baseline_mm)
    pts = raw
    if opts.expansion_ppm_per_k is not None:
        pts = correct_to_reference(raw, opts.expansion_ppm_per_k, reference_c=opts.reference_c, datum_mm=opts.datum_mm)
    iso = evaluate(pts)
    return Analysis(
        points=pts,
        iso=iso,
        vdi=evaluate_vdi3441(iso),
        compensation=compensation_table(iso, directional=opts.directional_compensation, zero_at_mm=opts.zero_at_mm),
        environment=summarize_environment(pts.extra, opts.reference_c),
        angles=evaluate_angles(pts, opts.pitch_baseline_mm, opts.yaw_baseline_mm, opts.beam_sign),
        options=opts,
        raw_points=raw,
        legacy=legacy,
        source=raw.source,
    )


def _fill(opts: AnalysisOptions, **defaults: Any) -> AnalysisOptions:
    from dataclasses import replace

    values = {k: v for k, v in defaults.items() if getattr(opts, k) is None and v is not None}
    return replace(opts, **values) if values else opts
