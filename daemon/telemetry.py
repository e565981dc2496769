"""Continuous publishing: axis state (~20 Hz), environment (~1 Hz), sample batches, log records.

Rates are in real time (what a viewer sees), whatever the simulator's time scale. At
time scale 1 the simulated instrument's stream runs on a chain of loop timers (its
``stream_due``: one loop iteration per batch) and the axis poll shares those wake-ups
(issue 16; benchmarks/NOTES.md has the measurements). Every
loop survives device errors: it logs once per kind of trouble, tries to reconnect a
lost device every few seconds, and goes on — a viewer sees the gap, the daemon stays up.
"""

from __future__ import annotations

import asyncio
import logging
import math
import time
from collections.abc import Callable

from axiscal.schemas import AxisState, EnvReading, Keys, LogRecord
from axiscal.schemas.common import clip

from .aio import cancel_all
from axiscal.bus import Bus
from axiscal.bus.samples import SampleArrays
from .clock import Clock
from .drivers.base import ConnectionLost, DriverError, Interferometer, MotionController

log = logging.getLogger("axiscal.daemon.telemetry")

AXIS_PERIOD_S = 0.05
AXIS_SLACK_S = 0.02  # the axes' own timer, this long after a poll is due, if the stream has not woken it
ENV_PERIOD_S = 1.0
RECONNECT_S = 2.0
CALL_TIMEOUT_S = 2.0
SAMPLES_PERIOD_S = 0.05  # at a time scale > 1: one small fresh batch per real 50 ms …
FAST_BATCH = 4  # … of a few samples, so the preview never holds up a capture's own reads


def _wake(fut: asyncio.Future) -> None:
    if not fut.done():
        fut.set_result(None)


class _Trouble:
    """Log a device problem once (and its end), not at every poll."""

    def __init__(self, what: str):
        self.what = what
        self.current: str | None = None
        self.last_reconnect = 0.0

    def fail(self, exc: BaseException) -> None:
        text = f"{type(exc).__name__}: {exc}"
        if text != self.current:
            log.warning("%s: %s", self.what, text)
            self.current = text

    def ok(self) -> None:
        if self.current is not None:
            log.info("%s: back to normal", self.what)
            self.current = None

    def due(self) -> bool:
        now = time.monotonic()
        if now - self.last_reconnect >= RECONNECT_S:
            self.last_reconnect = now
            return True
        return False


async def _reconnect(device, trouble: _Trouble) -> None:
    if trouble.due():
        try:
            await asyncio.wait_for(device.connect(), CALL_TIMEOUT_S)
            log.info("%s: reconnected", trouble.what)
        except (DriverError, OSError, asyncio.TimeoutError):
            pass


class Telemetry:
    """The daemon's continuous publishers; :meth:`start` them as tasks, :meth:`stop` cancels."""

    def __init__(self, bus: Bus, keys: Keys, clock: Clock, motion: dict[str, MotionController], ifm: Interferometer):
        self.bus, self.keys, self.clock = bus, keys, clock
        self.motion, self.ifm = motion, ifm
        self.env_listeners: list[Callable[[EnvReading], None]] = []
        self.last_env: EnvReading | None = None
        self.last_state: dict[str, AxisState] = {}
        self._tasks: list[asyncio.Task] = []
        self._stream_tick = -math.inf  # monotonic time of the real-time stream's last wake-up
        self._axes_due = math.inf
        self._axes_wake: asyncio.Future | None = None  # the axes' pause, while the stream may end it

    def start(self) -> None:
        loop = asyncio.get_running_loop()
        self._tasks = [
            loop.create_task(self._axes(), name="telemetry axes"),
            loop.create_task(self._env(), name="telemetry env"),
            loop.create_task(self._samples(), name="telemetry samples"),
        ]

    async def stop(self) -> None:
        await cancel_all(self._tasks)
        self._tasks = []

    async def _axes(self) -> None:
        pubs = {name: self.bus.publisher(self.keys.axis_state(name)) for name in self.motion}
        troubles = {name: _Trouble(f"axis {name}") for name in self.motion}
        while True:
            t0 = time.monotonic()
            for name, drv in self.motion.items():
                try:
                    snap = await asyncio.wait_for(drv.state(), CALL_TIMEOUT_S)
                except asyncio.CancelledError:
                    raise
                except (DriverError, OSError, asyncio.TimeoutError) as exc:
                    troubles[name].fail(exc)
                    if isinstance(exc, ConnectionLost):
                        await _reconnect(drv, troubles[name])
                    continue
                troubles[name].ok()
                msg = AxisState(
                    axis=name,
                    time=self.clock.now(),
                    position_mm=snap.position_mm,
                    velocity_mm_s=snap.velocity_mm_s,
                    enabled=snap.enabled,
                    homed=snap.homed,
                    moving=snap.moving,
                    in_position=snap.in_position,
                    fault_bits=int(snap.faults),
                    faults=snap.faults.names(),
                )
                self.last_state[name] = msg
                pubs[name].put(msg)
            await self._axes_pause(t0 + AXIS_PERIOD_S)

    async def _axes_pause(self, due: float) -> None:
        """Until ``due`` (monotonic). While the real-time sample stream flows, the stream's first
        wake-up after ``due`` ends the pause (:meth:`_axes_tick`), so the poll shares that
        wake-up instead of one of its own (issue 16: one timer for batch and state); a timer
        :data:`AXIS_SLACK_S` later covers a stream that stalls."""
        loop = asyncio.get_running_loop()
        if loop.time() - self._stream_tick > AXIS_PERIOD_S + AXIS_SLACK_S:  # no stream flowing: a timer of its own
            await asyncio.sleep(max(0.0, due - time.monotonic()))
            return
        fut = loop.create_future()
        timer = loop.call_at(due + AXIS_SLACK_S, _wake, fut)
        self._axes_due, self._axes_wake = due, fut
        try:
            await fut
        finally:
            timer.cancel()
            self._axes_wake = None

    def _axes_tick(self) -> None:
        """The real-time stream is awake (after a put): end the axes' pause if it is due."""
        self._stream_tick = now = time.monotonic()
        fut = self._axes_wake
        if fut is not None and now >= self._axes_due:
            _wake(fut)

    async def _samples_on_timer(self, pub, trouble: _Trouble, stream_due, scale: float) -> None:
        """The real-time stream of a driver that computes its batches on demand
        (``stream_due``, the simulated interferometer): a chain of loop timers, each putting
        the batch that is due — one loop iteration per batch, where the driver's async
        ``samples()`` costs a timer, a future and a task step (issue 16: −0.6 to −0.75 % of a
        core in bench_stream, same-run A/B). Returns when the driver says its gate is
        closed (the async stream then raises or waits as the device does); its errors
        propagate to the caller's handlers."""
        loop = asyncio.get_running_loop()
        done = loop.create_future()
        handle: asyncio.TimerHandle | None = None

        def tick() -> None:
            nonlocal handle
            try:
                batch, wait = stream_due()
                if batch is not None:
                    trouble.ok()
                    pub.put_payload(batch.payload())
                    self._axes_tick()
            except Exception as exc:  # noqa: BLE001 - to the caller, as the async stream's would be
                if not done.done():
                    done.set_exception(exc)
                return
            if wait is None:
                if not done.done():
                    done.set_result(None)
                return
            handle = loop.call_at(loop.time() + max(0.0, wait) / scale, tick)

        tick()
        try:
            await done
        finally:
            if handle is not None:
                handle.cancel()

    async def _env(self) -> None:
        pub = self.bus.publisher(self.keys.ifm_env())
        trouble = _Trouble("interferometer environment")
        while True:
            t0 = time.monotonic()
            try:
                env = await asyncio.wait_for(self.ifm.environment(), CALL_TIMEOUT_S)
            except asyncio.CancelledError:
                raise
            except (DriverError, OSError, asyncio.TimeoutError) as exc:
                trouble.fail(exc)
            else:
                trouble.ok()
                self.last_env = env
                pub.put(env)
                for listener in list(self.env_listeners):
                    try:
                        listener(env)
                    except Exception:  # noqa: BLE001
                        log.exception("env listener failed")
            await asyncio.sleep(max(0.0, ENV_PERIOD_S - (time.monotonic() - t0)))

    async def _samples(self) -> None:
        """Real time: the instrument's own stream. Faster than real time: a few fresh samples
        every 50 ms — a preview (a contiguous stream would be millions of samples per second,
        or fall behind), small so the capture's reads of the same instrument are not delayed."""
        # not express (Zenoh's unbatched sending): measured in bench_stream (issue 16) it saves ~20 % CPU
        # but drops batches when the process stalls for tens of ms — each message then takes a whole slot
        # of the transport's few-batch queue, and congestion control DROP discards the rest
        pub = self.bus.publisher(self.keys.ifm_samples())
        trouble = _Trouble("interferometer samples")
        scale = float(getattr(self.clock, "scale", 1.0))
        fast = not math.isfinite(scale) or scale > 1.0
        lockstep = bool(getattr(self.clock, "lockstep", False))
        batch = FAST_BATCH
        while True:
            try:
                if fast:
                    while True:
                        t0, sim0 = time.monotonic(), self.clock.now()
                        try:
                            b = await asyncio.wait_for(self.ifm.read(batch), CALL_TIMEOUT_S)
                        except asyncio.TimeoutError:
                            if lockstep and self.clock.now() == sim0:
                                continue  # idle lockstep cell: simulated time stands still, no samples are due
                            raise
                        trouble.ok()
                        pub.put(b)
                        await asyncio.sleep(max(0.0, SAMPLES_PERIOD_S - (time.monotonic() - t0)))
                else:
                    due = getattr(self.ifm, "stream_due", None)  # batches computed on demand: our own timer
                    if due is not None and not lockstep:
                        await self._samples_on_timer(pub, trouble, due, scale)
                    async for b in self.ifm.samples():
                        trouble.ok()
                        if isinstance(b, SampleArrays):  # numpy rows: their payload is written from the arrays
                            pub.put_payload(b.payload())
                        else:
                            pub.put(b)
                        self._axes_tick()
                    await asyncio.sleep(1.0)  # stream ended (device closed): try again later
            except asyncio.CancelledError:
                raise
            except (DriverError, OSError, asyncio.TimeoutError) as exc:
                trouble.fail(exc)
                if isinstance(exc, ConnectionLost):
                    await _reconnect(self.ifm, trouble)
                await asyncio.sleep(0.5)


_LEVELS = {logging.DEBUG: "debug", logging.INFO: "info", logging.WARNING: "warning", logging.ERROR: "error", logging.CRITICAL: "critical"}


class BusLogHandler(logging.Handler):
    """Publishes ``axiscal.*`` log records as :class:`LogRecord` on ``…/log`` (reliable).

    ``extra={"run_id": …, "job_id": …}`` on a log call fills those fields. Safe from any
    thread: the put happens on the loop.
    """

    def __init__(self, bus: Bus, keys: Keys, clock: Clock, level: int = logging.INFO):
        super().__init__(level)
        self.bus, self.key, self.clock = bus, keys.log(), clock
        self.loop = asyncio.get_running_loop()

    def emit(self, record: logging.LogRecord) -> None:
        try:
            level = _LEVELS.get(record.levelno, "critical" if record.levelno > logging.CRITICAL else "info")
            msg = LogRecord(
                time=self.clock.now(),
                level=level,  # type: ignore[arg-type]
                source=record.name,
                message=clip(record.getMessage() + (f"\n{self.format_exc(record)}" if record.exc_info else "")),
                run_id=getattr(record, "run_id", None),
                job_id=getattr(record, "job_id", None),
            )
            self.loop.call_soon_threadsafe(self._put, msg)
        except RuntimeError:
            pass  # loop closed
        except Exception:  # noqa: BLE001
            self.handleError(record)

    def format_exc(self, record: logging.LogRecord) -> str:
        import traceback

        return "".join(traceback.format_exception(*record.exc_info)).strip() if record.exc_info else ""

    def _put(self, msg: LogRecord) -> None:
        try:
            self.bus.put(self.key, msg, reliable=True)
        except Exception:  # noqa: BLE001 - the bus is closing
            pass
