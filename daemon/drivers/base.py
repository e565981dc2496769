"""Driver interfaces the daemon talks to; every backend (sim, ACS, SIOS, attocube) implements one.

Kept small and async, after ophyd-async's device/backend split: the sequencer only
ever sees these two protocols, never a wire format.
"""

from __future__ import annotations

from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

# the motion vocabulary (axiscal.daemon.motion) is part of the driver interface: importable from here too
from axiscal.daemon.motion import MOTION_FIELDS, Bound, Fault, MotionLimits, MotorStatus, tighter  # noqa: F401
from axiscal.bus.samples import SampleArrays
from axiscal.schemas import DeviceIdentity, EnvReading, SampleBatch


class DriverError(Exception):
    """A device refused or failed a command; the message is meant for the operator."""


class ConnectionLost(DriverError):
    """The link to the device is gone (closed, reset, or it stopped answering)."""


class DeviceTimeout(DriverError):
    """The device did not answer or finish within the allowed time."""


class MotionFault(DriverError):
    """The axis reported a fault (limit, drive alarm, position error) during a command."""

    def __init__(self, message: str, faults: "Fault" = None):  # type: ignore[assignment]
        super().__init__(message)
        self.faults = faults


@dataclass(frozen=True, slots=True)
class AxisSnapshot:
    """One read of an axis: feedback position and the status words, decoded."""

    position_mm: float
    velocity_mm_s: float
    status: MotorStatus
    faults: Fault
    homed: bool
    reference_mm: float | None = None  # commanded (RPOS)

    @property
    def enabled(self) -> bool:
        return MotorStatus.ENABLED in self.status

    @property
    def moving(self) -> bool:
        return MotorStatus.MOVING in self.status

    @property
    def in_position(self) -> bool:
        return MotorStatus.IN_POSITION in self.status


@dataclass(frozen=True, slots=True)
class MotionParams:
    velocity_mm_s: float
    acceleration_mm_s2: float
    deceleration_mm_s2: float
    jerk_mm_s3: float


@dataclass(frozen=True, slots=True)
class ErrorMap:
    """1D error map: the controller adds ``corrections_mm`` (interpolated) to the command.

    Positions must be equidistant for ACS ``ERRORMAP1D`` (base + step); drivers resample.
    """

    positions_mm: list[float]
    corrections_mm: list[float]


@runtime_checkable
class MotionController(Protocol):
    """One axis of a motion controller."""

    async def connect(self) -> None: ...
    async def close(self) -> None: ...
    async def identity(self) -> DeviceIdentity: ...
    async def enable(self) -> None: ...
    async def disable(self) -> None: ...
    async def home(self, timeout_s: float = 120.0) -> None:
        """Run the homing routine and wait until it is done."""
        ...
    async def set_motion(self, params: MotionParams) -> None: ...
    async def soft_limits(self) -> tuple[float, float]:
        """(left, right) software limits in mm as the controller has them."""
        ...
    # optional: ``async def motion_limits(self) -> MotionLimits`` — the controller's maximum
    # velocity / acceleration / jerk; the daemon reads it with getattr, so older drivers need not have it
    async def move_absolute(self, position_mm: float) -> None:
        """Start an absolute move; returns once the controller accepted it."""
        ...
    async def wait_in_position(self, timeout_s: float) -> AxisSnapshot:
        """Wait until the move is done and the axis is in position; raises MotionFault / DeviceTimeout."""
        ...
    async def state(self) -> AxisSnapshot: ...
    async def halt(self) -> None:
        """Decelerate to a stop (controlled)."""
        ...
    async def kill(self) -> None:
        """Stop at once and disable."""
        ...
    async def clear_faults(self) -> None: ...
    async def upload_error_map(self, table: ErrorMap) -> None: ...
    async def set_error_map(self, enabled: bool) -> None: ...


@runtime_checkable
class Interferometer(Protocol):
    """A three-channel displacement interferometer with a weather station."""

    sample_rate_hz: float

    async def connect(self) -> None: ...
    async def close(self) -> None: ...
    async def identity(self) -> DeviceIdentity: ...
    async def zero(self) -> None:
        """Set all channels to zero at the current position."""
        ...
    def samples(self) -> AsyncIterator[SampleBatch | SampleArrays]:
        """Endless stream of sample batches (mm, as the instrument reports them) until closed;
        a driver that computes them as numpy arrays yields :class:`SampleArrays` (same payload).
        Optional: ``stream_due() -> (batch | None, seconds until the next | None)``, the same
        stream without a coroutine (the simulated driver), which the telemetry then runs on
        its own loop timers."""
        ...
    async def read(self, n: int = 1) -> SampleBatch:
        """The next ``n`` samples (blocking until they exist)."""
        ...
    async def environment(self) -> EnvReading: ...


class BatchReader:
    """``samples()`` for instruments polled in blocks: ``read(batch)`` until :meth:`close`.

    A mixin for drivers whose device has no push stream of its own (attocube JSON-RPC,
    the SIOS library); the subclass sets ``batch`` and ``_closed`` and implements ``read``.
    """

    batch: int
    _closed: bool

    async def read(self, n: int = 1) -> SampleBatch:  # pragma: no cover - the subclass reads
        raise NotImplementedError

    async def samples(self) -> AsyncIterator[SampleBatch]:
        """Batches of ``batch`` samples until closed; ConnectionLost if the device goes away."""
        while not self._closed:
            try:
                batch = await self.read(self.batch)
            except ConnectionLost:
                if self._closed:
                    return
                raise
            yield batch
