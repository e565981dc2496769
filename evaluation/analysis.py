"""One call from a points table (or legacy export) to every figure the cell reports.

The CLI's ``axiscal analyze`` and the analysis worker both go through :func:`analyze`,
so a figure on screen, in ``results.json`` and on the certificate is the same number.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from .angles import AngleResult, angle_convention, apply_beam_sign, evaluate_angles
from .compensation import CompensationTables, compensation_table
from .conformance import Verdict, assess
from .environment import summarize_environment
from .errors import InputError
from .iso230_2 import IsoResult, evaluate
from .legacyformat import is_legacy_file
from .points import Points, ReadOptions, as_points, load_points
from .thermal import correct_to_reference
from .vdi3441 import VdiResult, evaluate_vdi3441

if TYPE_CHECKING:  # the legacy reader and the conformity statement load only for the inputs that need them
    from .conformity import ConformityRequest
    from .legacy import LegacyImport, LegacyOptions


@dataclass(frozen=True, slots=True)
class AnalysisOptions:
    """Everything that changes the numbers, recorded in data.json so a result can be redone.

    ``expansion_ppm_per_k`` switches the material correction to ``reference_c`` on (the
    table then needs ``material_temp_c``); ``datum_mm`` is where the interferometer was
    zeroed (the fixed point of that correction); baselines give pitch/yaw from ch1..ch3.
    ``beam_sign = -1`` says the table's readings fall as the axis moves up: the
    displacement (about ``datum_mm``) and ch1..ch3 are mirrored before anything else
    (:func:`.angles.apply_beam_sign`); 1 for tables already signed, as the daemon's
    ``actual_mm`` is. ``channel_sign`` is the sign of ch1..ch3 when it is not ``beam_sign``:
    the daemon signs ``actual_mm`` at capture but records the channels raw (schema ≥ 2),
    so its runs give the program's beam sign here (None: ``beam_sign``).
    """

    reference_c: float = 20.0
    expansion_ppm_per_k: float | None = None
    datum_mm: float = 0.0
    pitch_baseline_mm: float | None = None
    yaw_baseline_mm: float | None = None
    beam_sign: int = 1
    channel_sign: int | None = None
    directional_compensation: bool = False
    zero_at_mm: float | None = None


@dataclass(frozen=True, slots=True)
class ProgramContext:
    """What the test program declared: changes no number, only what is said about them.

    ``execution`` (bidirectional/unidirectional) feeds the conformance check; ``axis``
    names the angles after ISO 230-1; ``capture_beam_sign`` is the sign the daemon
    already applied to ``actual_mm`` at capture (``AnalysisOptions.beam_sign`` is 1).
    """

    axis: str | None = None
    execution: str | None = None
    capture_beam_sign: int | None = None
    #: tolerances and decision rule for the conformity statement (evaluation/conformity.py)
    conformity: ConformityRequest | None = None


@dataclass(frozen=True, slots=True, eq=False)
class Analysis:
    points: Points
    iso: IsoResult
    vdi: VdiResult
    compensation: CompensationTables
    environment: dict[str, float]
    angles: AngleResult | None
    options: AnalysisOptions
    raw_points: Points
    legacy: LegacyImport | None = None
    source: str = ""
    meta: dict[str, Any] = field(default_factory=dict)
    conformance: dict[str, Verdict] = field(default_factory=dict)
    angle_convention: dict[str, Any] = field(default_factory=dict)
    context: ProgramContext = field(default_factory=ProgramContext)
    #: what the laboratory states for the uncertainty budget (schemas.uncertainty.BudgetInputs; None: the defaults)
    budget: Any = None


def load_input(path: str | os.PathLike[str], *, legacy: bool | None = None,
               legacy_options: LegacyOptions | None = None,
               read_options: ReadOptions | None = None) -> tuple[Points, LegacyImport | None]:
    """Points from a file; ``legacy=None`` detects a legacy time-series export by its header.

    ``read_options`` overrides the separator/decimal detection and sets the plausibility
    bound on deviations; how the file was read is in ``points.read_as``.
    """
    ro = read_options or ReadOptions()
    if legacy is None:
        legacy = is_legacy_file(path)
    if legacy:
        from .legacy import read_legacy

        imp = read_legacy(path, legacy_options, separator=ro.separator, decimal=ro.decimal,
                          max_deviation_um=ro.max_deviation_um)
        return imp.points, imp
    return load_points(path, ro), None


def analyze(data: Any, options: AnalysisOptions | None = None, *, legacy: LegacyImport | None = None,
            context: ProgramContext | None = None) -> Analysis:
    """Evaluate ``data`` (a path, :class:`Points` or a table) with ``options``."""
    opts = options or AnalysisOptions()
    ctx = context or ProgramContext()
    if isinstance(data, (str, os.PathLike)) and legacy is None:
        raw, legacy = load_input(data, read_options=ReadOptions(beam_sign=opts.beam_sign, datum_mm=opts.datum_mm))
    else:
        raw = as_points(data)
    if legacy is not None:
        if opts.beam_sign != 1:
            raise InputError("a beam sign for a legacy export goes in its '# beam_sign: -1' header line, "
                             "not in the analysis options", source=raw.source)
        lo = legacy.options
        opts = _fill(opts, pitch_baseline_mm=lo.pitch_baseline_mm, yaw_baseline_mm=lo.yaw_baseline_mm)
    pts = apply_beam_sign(raw, opts.beam_sign, opts.datum_mm, channel_sign=opts.channel_sign)
    if opts.expansion_ppm_per_k is not None:
        pts = correct_to_reference(pts, opts.expansion_ppm_per_k, reference_c=opts.reference_c, datum_mm=opts.datum_mm)
    iso = evaluate(pts)
    angles = evaluate_angles(pts, opts.pitch_baseline_mm, opts.yaw_baseline_mm)
    if legacy is not None:
        sign = legacy.options.beam_sign
    elif ctx.capture_beam_sign is not None:
        sign = ctx.capture_beam_sign
    else:
        sign = opts.beam_sign
    return Analysis(
        points=pts,
        iso=iso,
        vdi=evaluate_vdi3441(iso),
        compensation=compensation_table(iso, directional=opts.directional_compensation, zero_at_mm=opts.zero_at_mm),
        environment=summarize_environment(pts.extra, opts.reference_c),
        angles=angles,
        options=opts,
        raw_points=raw,
        legacy=legacy,
        source=raw.source,
        conformance=assess(iso, execution=ctx.execution),
        angle_convention=angle_convention(angles, beam_sign=sign, axis=ctx.axis,
                                          pitch_baseline_mm=opts.pitch_baseline_mm,
                                          yaw_baseline_mm=opts.yaw_baseline_mm) if angles is not None else {},
        context=ctx,
    )


def _fill(opts: AnalysisOptions, **defaults: Any) -> AnalysisOptions:
    from dataclasses import replace

    values = {k: v for k, v in defaults.items() if getattr(opts, k) is None and v is not None}
    return replace(opts, **values) if values else opts
