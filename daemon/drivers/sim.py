"""``sim`` backends: the driver interfaces on top of the in-process simulator.

They behave like the real drivers towards the daemon — asynchronous, clock-driven,
raising :class:`ConnectionLost`, :class:`DeviceTimeout` and :class:`MotionFault` — and
carry the fault switches the daemon's tests need: a dropped connection, a device that
stops answering, a drive fault in the middle of a move.
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import AsyncIterator

import numpy as np

from axiscal.bus.samples import SampleArrays, SampleRows
from axiscal.controllers.grid import TableError, resample_equidistant
from axiscal.daemon.clock import MIN_REAL_SLEEP_S, Clock
from axiscal.daemon.sim.axis import SimAxis
from axiscal.daemon.sim.errors import SimCommandError
from axiscal.daemon.sim.interferometer import SimInterferometer
from axiscal.schemas import DeviceIdentity, EnvReading, SampleBatch
from axiscal.schemas.errormap_state import ErrorMapState

from .errormap_state import sim_error_map_state
from .base import AxisSnapshot, Bound, MotorStatus, ConnectionLost, DeviceTimeout, DriverError, ErrorMap, Fault, MotionFault, MotionLimits, MotionParams

__all__ = ["SimMotionController", "SimInterferometerDriver"]

#: simulated seconds between status polls on a lockstep clock when nothing is scheduled to change
LOCKSTEP_POLL_S = 0.02

#: the most a stream batch holds after a stall, in batches of ``batch_size`` (the rest follows at once)
MAX_BATCHES = 10

#: stream batches computed at once when nothing can change them (see SimInterferometerDriver._stream_block)
AHEAD_BATCHES = 10

#: simulated seconds a lockstep axis is given after a move that outlived its job (e^-60 of the oscillation)
RING_DOWN_S = 1.0

_BLOCKING = Fault.DRIVE_ALARM | Fault.CRITICAL_POSITION_ERROR | Fault.POSITION_ERROR | Fault.LEFT_LIMIT | Fault.RIGHT_LIMIT


class _Faultable:
    """Connection state shared by both sim drivers: connected, dropped, hung."""

    _name = "device"

    def __init__(self) -> None:
        self._connected = False
        self._dropped = False
        self._hung = False
        self._drop_at = math.inf
        self._hang_at = math.inf

    def drop_connection(self, at: float | None = None) -> None:
        """From now (or simulated time ``at``) every call raises ConnectionLost, as if the cable was pulled."""
        if at is None:
            self._dropped = True
        else:
            self._drop_at = float(at)

    def hang(self, hung: bool = True, at: float | None = None) -> None:
        """From now (or ``at``) every call blocks until :meth:`restore`: the caller's timeout has to fire."""
        if at is None:
            self._hung = hung
        else:
            self._hang_at = float(at)

    def restore(self) -> None:
        self._dropped = False
        self._hung = False
        self._drop_at = math.inf
        self._hang_at = math.inf

    async def _gate(self) -> None:
        now = self.clock.now()
        if now >= self._drop_at:
            self._dropped, self._drop_at = True, math.inf
        if now >= self._hang_at:
            self._hung, self._hang_at = True, math.inf
        if self._dropped:
            self._connected = False
            raise ConnectionLost(f"connection to the simulated {self._name} was lost")
        if self._hung:
            while self._hung:
                await asyncio.sleep(0.05)
            if self._dropped:
                raise ConnectionLost(f"connection to the simulated {self._name} was lost")
            # Like the ACS emulator, a frozen controller drops what it was sent meanwhile: a
            # command its caller gave up on (a halt after a timeout) must not run late, in the
            # middle of the next job's move.
            raise DeviceTimeout(f"the simulated {self._name} did not answer (it was hung)")
        if not self._connected:
            raise ConnectionLost(f"the simulated {self._name} is not connected (call connect first)")


def _poll_step(next_change_s: float, cap_s: float, to_deadline_s: float) -> float:
    """Simulated seconds to the next in-position poll: the next change, at most ``cap_s``, not
    past the deadline, never 0 (one formula for the poll loop and the polls it skips)."""
    return max(min(next_change_s if math.isfinite(next_change_s) else cap_s, cap_s, max(0.0, to_deadline_s)), 1e-6)


class SimMotionController(_Faultable):
    """One simulated axis as a :class:`~axiscal.daemon.drivers.base.MotionController`."""

    _name = "motion controller"

    def __init__(self, axis: SimAxis, clock: Clock | None = None, name: str = "X", poll_s: float = 0.005):
        super().__init__()
        self.axis = axis
        self.clock = clock or axis.clock
        self.name = name
        self.poll_s = poll_s
        self.uploaded_map: ErrorMap | None = None  # the table this driver last uploaded

    # ------------------------------------------------------------------ fault injection
    def inject_drive_fault(self, after_s: float = 0.0) -> None:
        """A drive alarm ``after_s`` simulated seconds from now (mid-move if a move is running)."""
        self.axis.inject_drive_fault(after_s=after_s)

    # ------------------------------------------------------------------ interface
    async def connect(self) -> None:
        if self._dropped:
            raise ConnectionLost("the simulated motion controller does not answer")
        self._connected = True

    async def close(self) -> None:
        self._connected = False

    async def identity(self) -> DeviceIdentity:
        await self._gate()
        return DeviceIdentity(role="motion", driver="sim", model="ACS SPiiPlus CMhp (simulated)", serial=f"SIM-ACS-{self.axis.seed}",
                              firmware="sim-1", address=f"axis {self.axis.index}")

    def _call(self, fn, *args):
        try:
            return fn(*args)
        except SimCommandError as e:
            faults = self.axis.faults()
            if faults:
                raise MotionFault(f"axis {self.name}: {e.message}", faults) from None
            raise DriverError(f"axis {self.name}: {e.message} (error {e.code})") from None

    async def enable(self) -> None:
        await self._gate()
        self._call(self.axis.enable)

    async def disable(self) -> None:
        await self._gate()
        self._call(self.axis.disable)

    async def home(self, timeout_s: float = 120.0) -> None:
        await self._gate()
        self._call(self.axis.home)
        deadline = self.clock.now() + timeout_s
        while True:
            await self._gate()
            if self.axis.homed:
                return
            f = self.axis.faults()
            if f & _BLOCKING or not self.axis.enabled():
                raise MotionFault(f"axis {self.name}: homing failed ({', '.join(f.names()) or 'motor disabled'})", f)
            if self.clock.now() >= deadline:
                raise DeviceTimeout(f"axis {self.name}: homing did not finish within {timeout_s:g} s")
            await self.clock.sleep(self._sleep_for(deadline))

    async def set_motion(self, params: MotionParams) -> None:
        await self._gate()
        self._call(self.axis.set_velocity, params.velocity_mm_s)
        self._call(self.axis.set_acceleration, params.acceleration_mm_s2)
        self._call(self.axis.set_deceleration, params.deceleration_mm_s2)
        self._call(self.axis.set_jerk, params.jerk_mm_s3)

    async def soft_limits(self) -> tuple[float, float]:
        await self._gate()
        return self.axis.soft_limits

    async def motion_limits(self) -> MotionLimits:
        """The ranges the simulated controller accepts for VEL, ACC, DEC and JERK (``[simulator.axis]`` max_*)."""
        await self._gate()
        m = self.axis.model
        src = "the simulated controller ([simulator.axis] {})".format
        return {
            "velocity_mm_s": Bound(m.max_velocity_mm_s, src("max_velocity_mm_s")),
            "acceleration_mm_s2": Bound(m.max_acceleration_mm_s2, src("max_acceleration_mm_s2")),
            "deceleration_mm_s2": Bound(m.max_acceleration_mm_s2, src("max_acceleration_mm_s2")),
            "jerk_mm_s3": Bound(m.max_jerk_mm_s3, src("max_jerk_mm_s3")),
        }

    async def move_absolute(self, position_mm: float) -> None:
        await self._gate()
        self._call(self.axis.move_to, position_mm)

    def _sleep_for(self, deadline: float) -> float:
        """Sleep until the next thing can change, but wake at least every ~20 ms of real time.

        On a lockstep clock the cap is simulated time (:data:`LOCKSTEP_POLL_S`), so when a
        poll finds the axis in position does not depend on the time scale.
        """
        now = self.clock.now()
        nxt = self.axis.next_change_s()
        cap = LOCKSTEP_POLL_S if getattr(self.clock, "lockstep", False) else 0.02 * getattr(self.clock, "scale", 1.0)
        if not math.isfinite(cap):
            cap = 1.0
        return _poll_step(nxt, cap, deadline - now)

    async def wait_in_position(self, timeout_s: float) -> AxisSnapshot:
        """Poll until in position; each poll asks only faults/enabled/in-position (``SimAxis.motion_poll``),
        the full snapshot is read once, at the instant the axis is in position (issue 16).
        Polls whose answer is known are not made (:meth:`_quiet_sleep`)."""
        deadline = self.clock.now() + timeout_s
        while True:
            await self._gate()
            faults, enabled, in_position = self.axis.motion_poll()
            if faults & _BLOCKING:
                raise MotionFault(f"axis {self.name}: {', '.join(faults.names())} during the move", faults)
            if not enabled:
                raise MotionFault(f"axis {self.name}: motor disabled during the move", faults)
            if in_position:
                return await self.state()
            if self.clock.now() >= deadline:
                raise DeviceTimeout(f"axis {self.name}: not in position within {timeout_s:g} s (at {self.axis.feedback_mm():.4f} mm)")
            await self.clock.sleep(self._quiet_sleep(deadline))

    def _quiet_sleep(self, deadline: float) -> float:
        """The sleep to the next poll whose answer is not known yet, on the poll grid of :meth:`_sleep_for`.

        On a lockstep clock the polls before :meth:`SimAxis.quiet_until` (the profile runs, the
        servo settles, no event is due, no scheduled drop or hang, before the deadline) answer
        as this one did, and a wait shorter than the loop can honour only yields
        (``daemon.clock.MIN_REAL_SLEEP_S``): such polls are skipped — their instants computed
        with the same arithmetic, so the clock lands on the very poll instant (bit for bit)
        the poll-by-poll loop reaches, and every run is what it was — and the task sleeps once
        to the first poll at the horizon or one loop-honourable wait away. A seed move at
        time scale 10 000 is two polls instead of ~30 loop iterations (issue 16 goal 1); at
        time scale 1 every poll is a real 20 ms sleep and nothing is skipped. A command from
        another task is seen at the next poll, as before (it can only come while this one sleeps).
        """
        dt = self._sleep_for(deadline)
        clock = self.clock
        if not getattr(clock, "lockstep", False):
            return dt
        now = clock.now()
        horizon = min(self.axis.quiet_until(), self._drop_at, self._hang_at, deadline)
        span = MIN_REAL_SLEEP_S * clock.scale  # the simulated time one loop-honourable wait covers
        v = now + dt
        if v >= horizon or v - now >= span:
            return dt
        cands = self.axis.change_times()
        while True:  # the next poll instant exactly as _sleep_for + LockstepClock.sleep would reach it
            future = [c - v for c in cands if c > v]
            nxt = min(future) if future else math.inf
            v = v + _poll_step(nxt, LOCKSTEP_POLL_S, deadline - v)
            if v >= horizon or v - now >= span:
                break
        out = v - now
        return out if now + out == v else dt  # a sleep of v - now must land on v (exact unless now is tiny)

    async def state(self) -> AxisSnapshot:
        await self._gate()
        a = self.axis
        return AxisSnapshot(
            position_mm=a.feedback_mm(),
            velocity_mm_s=a.velocity_mm_s(),
            status=a.status(),
            faults=a.faults(),
            homed=a.homed,
            reference_mm=a.reference_mm(),
        )

    async def halt(self) -> None:
        await self._gate()
        self._call(self.axis.halt)
        await self.finish_motion()

    async def finish_motion(self, max_s: float = 600.0) -> None:
        """On a lockstep clock, let the motion the axis still executes end in simulated time.

        Simulated time moves only when slept on; a job that ends while the axis is still
        moving (a halt decelerating, a move whose controller link was lost or hung) would
        otherwise leave it moving forever. The physical axis needs no link, so no gate.
        No-op on other clocks, where time runs on by itself.
        """
        if not getattr(self.clock, "lockstep", False) or not self.axis.status() & MotorStatus.MOVING:
            return
        end = self.clock.now() + max_s
        while self.axis.status() & MotorStatus.MOVING and self.clock.now() < end:
            nxt = self.axis.next_change_s()
            await self.clock.sleep(min(nxt, 1.0) if math.isfinite(nxt) else LOCKSTEP_POLL_S)
        await self.clock.sleep(RING_DOWN_S)  # and the servo's settling oscillation dies away

    async def kill(self) -> None:
        await self._gate()
        self._call(self.axis.kill)

    async def clear_faults(self) -> None:
        await self._gate()
        self._call(self.axis.clear_faults)

    async def upload_error_map(self, table: ErrorMap) -> None:
        await self._gate()
        try:
            grid = resample_equidistant(table.positions_mm, table.corrections_mm)  # ERRORMAP1D: base + step
        except TableError as exc:
            raise DriverError(f"cannot upload the error map: {exc}") from None
        self._call(self.axis.set_error_map, grid.base_mm, grid.step_mm, grid.values.tolist())
        self.uploaded_map = table

    async def set_error_map(self, enabled: bool) -> None:
        await self._gate()
        self._call(self.axis.set_error_map_enabled, enabled)

    async def error_map_state(self) -> ErrorMapState:
        """Whether the simulated controller applies its map (it knows); the table's hash if this driver uploaded it."""
        await self._gate()
        return sim_error_map_state(self.axis.error_map_enabled, self.axis.error_map is not None, self.uploaded_map)


class SimInterferometerDriver(_Faultable):
    """The simulated triple-beam interferometer as an :class:`~axiscal.daemon.drivers.base.Interferometer`.

    At a high time scale the instrument's 10 kHz would be millions of samples per real
    second; the stream then carries every ``decimation``-th grid sample so at most
    ``max_real_rate_hz`` samples per real second flow (``sample_rate_hz`` reports the
    effective rate; ``first_index`` is the instrument's grid index). ``read`` always
    returns consecutive grid samples.
    """

    _name = "interferometer"

    def __init__(self, ifm: SimInterferometer, clock: Clock | None = None, batch_size: int = 100, max_real_rate_hz: float = 10_000.0):
        super().__init__()
        self.ifm = ifm
        self.clock = clock or ifm.clock
        self.batch_size = int(batch_size)
        scale = getattr(self.clock, "scale", 1.0)
        if not math.isfinite(scale):
            scale = 1.0
        self.decimation = max(1, int(math.ceil(ifm.sample_rate_hz * scale / max_real_rate_hz)))
        self.sample_rate_hz = ifm.sample_rate_hz / self.decimation
        self._seq = 0
        self._stream_k: int | None = None  # stream_due's next grid index
        self._last_read_k = -(2**62)
        self._ahead: tuple[tuple, int, SampleRows] | None = None  # (inputs key, first index, block): _stream_block

    def interrupt_beam(self, duration_s: float) -> None:
        self.ifm.interrupt_beam(duration_s)

    def inject_spike(self, magnitude_mm: float = 0.005, duration_s: float = 0.002) -> None:
        self.ifm.inject_spike(magnitude_mm, duration_s)

    async def connect(self) -> None:
        if self._dropped:
            raise ConnectionLost("the simulated interferometer does not answer")
        self._connected = True

    async def close(self) -> None:
        self._connected = False

    async def identity(self) -> DeviceIdentity:
        await self._gate()
        return self.ifm.identity

    async def zero(self) -> None:
        await self._gate()
        self.ifm.zero()

    def _batch(self, k: np.ndarray) -> SampleBatch:
        b = self.ifm.samples_k(k)
        self._seq += 1
        return SampleBatch(
            seq=self._seq,
            first_index=int(k[0]) if k.size else 0,
            t=b.t.tolist(),
            ch1_mm=b.ch1.tolist(),
            ch2_mm=b.ch2.tolist(),
            ch3_mm=b.ch3.tolist(),
            status=b.status.tolist(),
        )

    def _open_at(self, now: float) -> bool:
        """:meth:`_gate` would pass at ``now`` without waiting (checked without a coroutine)."""
        return self._connected and not (self._dropped or self._hung) and now < self._drop_at and now < self._hang_at

    async def _wait_until(self, t: float) -> None:
        while True:
            now = self.clock.now()
            if not self._open_at(now):  # the common case costs no coroutine (issue 16: per batch)
                await self._gate()
                now = self.clock.now()
            if now >= t:
                return
            await self.clock.sleep(t - now)

    def _next_k(self, t: float) -> int:
        d = self.decimation
        k = self.ifm.index_at(t)
        return -(-k // d) * d

    async def samples(self) -> AsyncIterator[SampleArrays]:
        """Batches of at least ``batch_size`` samples, each sent once its last sample exists.

        The loop wakes up to a millisecond after that (an asyncio timer rounds up to the
        next millisecond, and the loop has other work); the batch then holds every sample
        that exists by the wake-up — a few more than ``batch_size`` — so its newest sample
        is never older than the wake-up and a subscriber's latency is the send path's, not
        the timer's (issue 16). After a stall, at most :data:`MAX_BATCHES` batches' worth go at once.

        Each batch is a :class:`~axiscal.bus.samples.SampleArrays`: a slice of the block
        :meth:`_stream_block` computed ahead, its payload written from that block's bytes
        (no Python float per sample); grid times by float division, as ``time_of`` does.
        """
        await self._gate()
        d, rate = self.decimation, self.ifm.sample_rate_hz
        k = self._next_k(self.clock.now())
        while self._connected:
            await self._wait_until((k + d * (self.batch_size - 1)) / rate)
            now = self.clock.now()
            last = self.ifm.index_at(now)
            if last / rate > now:
                last -= 1  # the newest sample that exists: time <= now
            n = min(max(self.batch_size, (last - k) // d + 1), MAX_BATCHES * self.batch_size)
            rows, start = self._stream_block(k, n)
            self._seq += 1
            yield SampleArrays(self._seq, k, rows, start, n)
            k += d * n

    def stream_due(self) -> tuple[SampleArrays | None, float | None]:
        """The stream of :meth:`samples` without a coroutine, for a caller that wakes on its
        own timer (the daemon's telemetry: one loop iteration per batch instead of a timer,
        a future and a task step; issue 16): the batch whose last sample exists now (or
        None, not due yet) and the simulated seconds until the next one is due.
        ``(None, None)`` when :meth:`_gate` would not pass at once (dropped, hung, closed):
        then :meth:`samples` takes over, which raises or waits as the device does; the
        stream starts afresh at the next call."""
        now = self.clock.now()
        if not self._open_at(now):
            self._stream_k = None
            return None, None
        d, rate = self.decimation, self.ifm.sample_rate_hz
        k = self._stream_k
        if k is None:
            k = self._stream_k = self._next_k(now)
        batch = None
        if (k + d * (self.batch_size - 1)) / rate <= now:  # the same batch samples() sends at this wake-up
            last = self.ifm.index_at(now)
            if last / rate > now:
                last -= 1
            n = min(max(self.batch_size, (last - k) // d + 1), MAX_BATCHES * self.batch_size)
            rows, start = self._stream_block(k, n)
            self._seq += 1
            batch = SampleArrays(self._seq, k, rows, start, n)
            k = self._stream_k = k + d * n
        return batch, (k + d * (self.batch_size - 1)) / rate - now

    def _stream_block(self, k: int, n: int) -> tuple[SampleRows, int]:
        """The block holding the stream's ``n`` samples from grid index ``k`` (every
        ``decimation``-th), and where they start in it. A block is computed
        :data:`AHEAD_BATCHES` batches at a time: one numpy pass per ~100 ms instead of one per
        batch (issue 16: the simulator's per-call overhead, not its arithmetic, was most of
        the stream's CPU), and encoded once (bus/samples.py).

        The same numbers as computing each batch when it is due: a block is used only while
        :meth:`SimInterferometer.inputs_key` is unchanged (no command, zero or fault window
        since) and reaches no further than the axis's next scheduled event.
        """
        key, d, ahead = self.ifm.inputs_key(), self.decimation, self._ahead
        if ahead is not None and ahead[0] == key and k >= ahead[1] and (k - ahead[1]) % d == 0:
            i = (k - ahead[1]) // d
            if i + n <= len(ahead[2]):
                return ahead[2], i
        kk = k + d * np.arange(max(n, AHEAD_BATCHES * self.batch_size), dtype=np.int64)
        fixed = self.ifm.fixed_before()
        if math.isfinite(fixed):
            kk = kk[: max(n, int(np.searchsorted(self.ifm.time_of(kk), fixed)))]
        b = self.ifm.samples_k(kk)
        rows = SampleRows(b.t, b.ch1, b.ch2, b.ch3, b.status)
        self._ahead = (self.ifm.inputs_key(), k, rows)
        return rows, 0

    async def read(self, n: int = 1) -> SampleBatch:
        """The next ``n`` samples of the instrument's own grid (the stream's decimation is for
        throughput only: a capture must not read different samples at another time scale)."""
        await self._gate()
        k0 = max(self.ifm.index_at(self.clock.now()), self._last_read_k + 1)  # never hand out a sample twice
        ks = k0 + np.arange(max(1, int(n)), dtype=np.int64)
        self._last_read_k = int(ks[-1])
        await self._wait_until(float(self.ifm.time_of(ks[-1])))
        return self._batch(ks)

    async def environment(self) -> EnvReading:
        await self._gate()
        return self.ifm.environment_reading()
