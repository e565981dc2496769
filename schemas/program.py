"""The test program: everything a job says about how to measure an axis (design §3).

Units are in the field names: ``_mm``, ``_mm_s`` (mm/s), ``_mm_s2``, ``_mm_s3``, ``_s``,
``_um``. Type checks happen when decoding; the checks that need more than one field
live in :mod:`axiscal.schemas.validation` so every problem is reported at once.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from .common import Base, Direction

PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
NonNegFloat = Annotated[float, msgspec.Meta(ge=0)]


class TargetList(Base, kw_only=True, tag="list", tag_field="kind"):
    """Explicit target positions in mm, in the order of travel (sorted on use)."""

    positions_mm: list[float]


class TargetRange(Base, kw_only=True, tag="range", tag_field="kind"):
    """``count`` targets from ``first_mm`` to ``last_mm``.

    ISO 230-2 recommends non-uniform spacing so periodic errors (pitch of a ball screw,
    encoder scale period) are sampled at different phases: ``random_offset_mm`` adds a
    reproducible offset in ±random_offset_mm to every inner target (drawn with ``seed``);
    the same offsets hold for all runs, so each target keeps one nominal position.
    """

    first_mm: float
    last_mm: float
    count: int
    random_offset_mm: NonNegFloat = 0.0
    seed: int = 0


Targets = TargetList | TargetRange


class Motion(Base, kw_only=True):
    """Motion profile parameters sent to the controller before the first move."""

    velocity_mm_s: PositiveFloat = 50.0
    acceleration_mm_s2: PositiveFloat = 4800.0
    deceleration_mm_s2: PositiveFloat | None = None  # None: same as acceleration
    jerk_mm_s3: PositiveFloat = 6000.0


class DwellCapture(Base, kw_only=True, tag="dwell", tag_field="kind"):
    """Wait ``settle_s`` after in-position, then average ``samples`` readings spread over ``dwell_s``."""

    settle_s: NonNegFloat = 0.5
    dwell_s: NonNegFloat = 6.0
    samples: Annotated[int, msgspec.Meta(ge=1)] = 10


class StabilityCapture(Base, kw_only=True, tag="stability", tag_field="kind"):
    """Capture once the reading stays inside ``window_um`` for ``min_time_s`` (Keysight 5530 style).

    If that does not happen within ``timeout_s`` after in-position the point is captured
    anyway and flagged ``stable=False``; ``samples`` readings over ``min_time_s`` are averaged.
    """

    settle_s: NonNegFloat = 0.0
    window_um: PositiveFloat = 0.5
    min_time_s: PositiveFloat = 0.5
    timeout_s: PositiveFloat = 10.0
    samples: Annotated[int, msgspec.Meta(ge=1)] = 10


Capture = DwellCapture | StabilityCapture


class InterferometerSetup(Base, kw_only=True):
    """How the interferometer's channels map onto the axis.

    ``channel`` (1..3) is the displacement observable (the seed used channel 2, the
    centre beam). ``beam_sign`` is +1 when the reading grows with the axis position.
    The triple-beam baselines (distance of the outer beams from the centre one) give
    pitch (channels 1/2) and yaw (channels 3/2) in µrad.
    """

    channel: Annotated[int, msgspec.Meta(ge=1, le=3)] = 2
    beam_sign: Literal[1, -1] = 1
    pitch_baseline_mm: PositiveFloat | None = None
    yaw_baseline_mm: PositiveFloat | None = None
    zero_at_datum: bool = True


class MaterialCompensation(Base, kw_only=True):
    """Nominal differential expansion correction of the scale to the reference temperature."""

    expansion_ppm_per_k: float
    sensors: list[int] = msgspec.field(default_factory=lambda: [0])
    reference_c: float = 20.0


class ReportMeta(Base, kw_only=True):
    """Certificate metadata (seed appendix B/C) and the plots to include."""

    machine_type: str = ""
    machine_number: str = ""
    customer: str = ""
    operator: str = ""
    axis_name: str = ""
    axis_manufacturer: str = ""
    axis_type: str = ""
    axis_serial: str = ""
    interferometer_model: str = ""
    interferometer_serial: str = ""
    interferometer_calibration_due: str = ""
    notes: str = ""
    plots: list[Literal["bidirectional", "directional", "runs", "angles", "environment"]] = (
        msgspec.field(default_factory=lambda: ["bidirectional", "directional", "runs", "angles", "environment"])
    )


class TestProgram(Base, kw_only=True):
    """An ISO 230-2 positioning test of one axis."""

    axis: str = "X"
    targets: Targets = msgspec.field(default_factory=lambda: TargetRange(first_mm=10.0, last_mm=163.0, count=10))
    runs: int = 5
    sequence: Literal["linear", "pendulum"] = "linear"
    execution: Literal["bidirectional", "unidirectional"] = "bidirectional"
    unidirectional_direction: Direction = "up"
    overrun_mm: NonNegFloat = 1.0
    motion: Motion = msgspec.field(default_factory=Motion)
    capture: Capture = msgspec.field(default_factory=DwellCapture)
    interferometer: InterferometerSetup = msgspec.field(default_factory=InterferometerSetup)
    material: MaterialCompensation | None = None
    report: ReportMeta = msgspec.field(default_factory=ReportMeta)
