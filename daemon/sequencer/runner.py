"""Execute an ISO 230-2 test program against the drivers, exactly as :func:`build_plan` says.

Order of a run: read the soft limits and check the whole plan; journal and publish the
run-start document; enable, home if not homed, set the motion parameters; approach the
datum (the first target) from below and zero the interferometer there; then every move
of the plan, capturing where it says so. Each captured point is journalled (flushed,
fsynced) before it is published: raw readings only (:meth:`TestRunner._point`); its window
and environment row go in the same write, fsynced off the critical path (store.journal).

Faults: a lost controller connection, a drive fault or a move timeout halts the axis
and fails the run with the reason. A bad interferometer signal (beam interruption)
retries the capture for ``beam_retry_timeout_s``; then the run pauses (``Paused``) until
the signal is back or a client resumes, and the target is approached again from the
correct side (back past it to the overrun side first) before capturing. A cancel halts
at once and ends the run ``aborted``; a daemon shutdown ends it ``interrupted``.

Resume: a run continued after an interruption re-zeroes at the datum (approached from
below, as at the start), approaches the next capture from its planned side and goes on
with the plan from there, so the journal ends with the full count.
"""

from __future__ import annotations

import asyncio
import time
import errno
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from axiscal.schemas import (
    CapturedPoint,
    DeviceIdentity,
    EnvReading,
    Paused,
    PlannedMove,
    PointCaptured,
    Progress,
    Resumed,
    RunEvent,
    RunStart,
    RunStatus,
    RunStop,
    TestProgram,
)

from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST

from ..drivers.errormap_state import read_state as read_error_map_state
from ..aio import uncancellable
from ..clock import Clock
from ..drivers.base import ConnectionLost, DeviceTimeout, DriverError, Interferometer, MotionController, MotionFault, MotionParams
from ..motion import missed_target
from axiscal.store.journal import OldRun, RunJournal, read_points
from .capture import Window, capture, capture_duration_s
from .control import RunControl
from .plan import build_plan, check_limits, resolve_targets

log = logging.getLogger("axiscal.daemon.runner")


#: times one capture may zero again after a beam break before the run pauses instead
MAX_REZEROS = 2

#: real seconds between fsyncs of the raw-sample and env rows (off the critical path; a point is
#: durable before it is published, its raw rows at most this much later, and at the run's end)
ROWS_SYNC_S = 1.0


class RunFailed(Exception):
    """The run cannot go on; the message is the reason in the RunStop."""


@dataclass
class RunSettings:
    """Knobs of the runner that are not part of the test program (clock seconds)."""

    cell: str = "cell1"
    software_version: str = ""
    beam_retry_timeout_s: float = 5.0
    beam_retry_interval_s: float = 0.5
    beam_poll_interval_s: float = 1.0
    home_timeout_s: float = 300.0
    move_timeout_s: float = 60.0  # floor of the per-move timeout (the move's own duration ×3 if longer)
    command_timeout_s: float = 5.0  # real seconds a single driver command may take (a hung device)
    halt_timeout_s: float = 5.0  # real seconds allowed for a halt on the way out
    signer: Any = None  # daemon.signing.Signer: seals every run-stop (None: runs are unsigned)
    #: RunStart's traceability fields for this run (schemas.traceability.run_start_fields)
    start_fields: dict = field(default_factory=dict)


@dataclass
class Timing:
    """Where a run's (clock) time went: what the benchmark subtracts from the wall time."""

    motion_s: float = 0.0
    settle_s: float = 0.0
    dwell_s: float = 0.0
    paused_s: float = 0.0


@dataclass
class RunHooks:
    """Callbacks into the daemon: publishing and job status. All synchronous and quick."""

    emit: Callable[[RunEvent], None] = lambda ev: None
    progress: Callable[[int, int], None] = lambda done, total: None
    state: Callable[[str], None] = lambda state: None  # "running" | "paused"


@dataclass
class TestRunner:
    run_id: str
    job_id: str
    program: TestProgram
    motion: MotionController
    ifm: Interferometer
    clock: Clock
    data_dir: Path
    control: RunControl = field(default_factory=RunControl)
    hooks: RunHooks = field(default_factory=RunHooks)
    settings: RunSettings = field(default_factory=RunSettings)
    resume: bool = False
    timing: Timing = field(default_factory=Timing)
    as_found_run: str | None = None  # a calibrate job's as-left run: its as-found run (RunStart.as_found_run)

    def __post_init__(self) -> None:
        self.targets = resolve_targets(self.program)
        self.plan = build_plan(self.program, self.targets)
        self.capture_index = [i for i, m in enumerate(self.plan) if m.capture]
        self.total = len(self.capture_index)
        self.done = 0
        self.journal: RunJournal | None = None
        self.stop_written = False  # the RunStop is in the journal (a full disk may refuse it)
        self._sealed: RunStop | None = None  # the stop as the daemon's key sealed it (kept if the disk refuses it)
        self.final_stop: RunStop | None = None  # set before the stop is published
        self.limits: tuple[float, float] | None = None
        self.datum_mm = self.targets[0]
        self._t0 = 0.0
        self._done_at_start = 0
        self._ch = self.program.interferometer.channel
        self._last_position: float | None = None
        self._count_lost = False  # the beam is back but the readings are invalid until a new zero
        self._rows_synced = time.monotonic()  # real time the raw rows were last fsynced (_sync_rows_soon)

    # ---- the run ----------------------------------------------------------------------
    async def run(self) -> RunStop:
        status: RunStatus = "ok"
        reason = ""
        try:
            await self._run()
        except asyncio.CancelledError:
            self.control.stopping = True
            status = "interrupted" if self.control.stop_reason == "shutdown" else "aborted"
            reason = "daemon shut down; resume the job to continue" if status == "interrupted" else "cancelled by a client"
        except (RunFailed, DriverError) as exc:
            status, reason = "failed", _reason(exc)
        except Exception as exc:  # noqa: BLE001 - a bug must still stop the axis and end the run
            log.exception("run %s failed unexpectedly", self.run_id)
            status, reason = "failed", f"internal error: {type(exc).__name__}: {exc}"
        self.control.stopping = True
        return await uncancellable(self._end(status, reason))

    async def _end(self, status: RunStatus, reason: str) -> RunStop:
        if status != "ok":
            await self._halt()
        await self._finish_motion()
        stop = RunStop(run_id=self.run_id, time=self.clock.now(), status=status, reason=reason, points=self.done,
                       wall_time=time.time())  # the cell clock for the run, the wall clock for people (schemas.clock)
        if self.journal is not None:
            try:
                stop = await asyncio.to_thread(self._finish_journal, stop)
                self.stop_written = True
            except OSError as exc:  # a full or broken disk must not swallow the stop
                stop = self._sealed or stop  # sealed from what was journalled; written later, when there is room
                log.error("run %s: cannot write the stop to the journal: %s", self.run_id, exc)
        self.final_stop = stop
        self.hooks.emit(stop)
        log.info("run %s ended %s with %d/%d points%s", self.run_id, status, self.done, self.total, f": {reason}" if reason else "",
                 extra={"run_id": self.run_id, "job_id": self.job_id})
        return stop

    async def _journal_io(self, fn, *args):
        """Journal I/O in a thread; a disk that fails (full, read-only) ends the run saying so."""
        try:
            return await asyncio.to_thread(fn, *args)
        except OSError as exc:
            code = errno.errorcode.get(exc.errno or 0, "OSError")
            raise RunFailed(f"cannot write the run journal in {self.data_dir}: {exc.strerror or exc} ({code})") from None
        except OldRun as exc:
            raise RunFailed(str(exc)) from None

    async def _open_journal(self, fn, *args) -> RunJournal:
        """Create or reopen the journal; a cancel meanwhile waits for it (the thread makes the
        files anyway), so the run's end closes it and writes its stop — no stop-less run."""
        task = asyncio.ensure_future(self._journal_io(fn, *args))
        try:
            return await asyncio.shield(task)
        except asyncio.CancelledError:
            self.journal = await uncancellable(task)
            raise

    def _finish_journal(self, stop: RunStop) -> RunStop:
        assert self.journal is not None
        signer = self.settings.signer

        def seal(d: Path, st: RunStop) -> RunStop:
            self._sealed = signer.seal(d, st)
            return self._sealed

        return self.journal.finish(stop, seal if signer is not None else None)

    async def _run(self) -> None:
        self._t0 = self.clock.now()
        limits = await self._call(self.motion.soft_limits())
        self.limits = (float(limits[0]), float(limits[1]))
        errs = check_limits(self.plan, self.targets, self.limits)
        if errs:
            raise RunFailed("; ".join(e.reason for e in errs))
        devices = await self._devices()
        start = RunStart(
            run_id=self.run_id,
            job_id=self.job_id,
            cell=self.settings.cell,
            time=self._t0,
            program=self.program,
            targets_mm=self.targets,
            plan=self.plan,
            soft_limits_mm=self.limits,
            datum_mm=self.datum_mm if self.program.interferometer.zero_at_datum else 0.0,
            devices=devices,
            software_version=self.settings.software_version,
            time_scale=float(getattr(self.clock, "scale", 1.0)),
            resumed=self.resume,
            public_key=self.settings.signer.public_key if self.settings.signer is not None else "",
            error_map=await read_error_map_state(self.motion),  # as found (issue 14 item 6)
            as_found_run=self.as_found_run,
            wall_time=time.time(),
            **self.settings.start_fields,
        )
        if self.resume:
            self.journal = await self._open_journal(RunJournal.reopen, self.data_dir, self.run_id, start)
            self.done = len(await asyncio.to_thread(read_points, self.journal.dir))
        else:
            self.journal = await self._open_journal(RunJournal.create, self.data_dir, start)
        self._done_at_start = self.done
        self.hooks.emit(start)
        self.hooks.progress(self.done, self.total)

        await self._prepare()
        await self._zero_at_datum()
        if self.done >= self.total:
            return
        first = self.capture_index[self.done]
        if self.done > 0:
            await self._approach_side(first)
        for idx in range(first, len(self.plan)):
            await self._checkpoint()
            mv = self.plan[idx]
            t_move = self.clock.now()
            await self._move(mv.position_mm)
            if mv.capture:
                await self._capture(idx, mv, t_move)

    # ---- steps ------------------------------------------------------------------------
    async def _call(self, coro, clock_timeout_s: float = 0.0):
        return await bounded_call(coro, self.clock, self.settings.command_timeout_s, clock_timeout_s)

    async def _devices(self) -> list[DeviceIdentity]:
        out = []
        for role, dev in (("motion", self.motion), ("interferometer", self.ifm)):
            try:
                out.append(await self._call(dev.identity()))
            except DriverError as exc:
                log.warning("cannot read the %s identity: %s", role, exc)
                out.append(DeviceIdentity(role=role, driver=type(dev).__name__))
        return out

    async def _prepare(self) -> None:
        m = self.program.motion
        await self._call(self.motion.enable())
        snap = await self._call(self.motion.state())
        if not snap.homed:
            log.info("axis %s not homed: homing", self.program.axis)
            await self._call(self.motion.home(self.settings.home_timeout_s), self.settings.home_timeout_s)
        await self._call(self.motion.set_motion(
            MotionParams(
                velocity_mm_s=m.velocity_mm_s,
                acceleration_mm_s2=m.acceleration_mm_s2,
                deceleration_mm_s2=m.deceleration_mm_s2 or m.acceleration_mm_s2,
                jerk_mm_s3=m.jerk_mm_s3,
            )
        ))

    async def _zero_at_datum(self) -> None:
        """Approach the first target from below (like every up capture) and zero there."""
        lo = self.targets[0] - self.program.overrun_mm
        await self._move(lo)
        await self._move(self.datum_mm)
        if self.program.interferometer.zero_at_datum:
            await self._settle()
            await self._call(self.ifm.zero())

    def _move_timeout(self, distance: float) -> float:
        return move_timeout(self.program.motion, distance, self.settings.move_timeout_s)

    async def _move(self, position: float) -> None:
        t = self.clock.now()
        here = self._last_position
        distance = abs(position - here) if here is not None else (self.limits[1] - self.limits[0] if self.limits else 1000.0)
        await self._call(self.motion.move_absolute(position))
        timeout = self._move_timeout(distance)
        snap = await self._call(self.motion.wait_in_position(timeout), timeout)
        if snap.faults:
            raise MotionFault(f"axis reports {', '.join(snap.faults.names())} after the move to {position:g} mm", snap.faults)
        if (missed := missed_target(snap.position_mm, position)) is not None:
            raise MotionFault(missed, snap.faults)  # a point captured there would be at the wrong target
        self._last_position = position
        self.timing.motion_s += self.clock.now() - t

    async def _settle(self) -> None:
        s = self.program.capture.settle_s
        if s > 0:
            t = self.clock.now()
            await self.clock.sleep(s)
            self.timing.settle_s += self.clock.now() - t

    async def _approach_side(self, idx: int) -> None:
        """Stand on the side the capture at plan index ``idx`` is approached from."""
        mv = self.plan[idx]
        sign = 1.0 if mv.direction == "up" else -1.0
        back = self.program.overrun_mm
        if back <= 0 and idx > 0:
            back = abs(mv.position_mm - self.plan[idx - 1].position_mm)
        back = back if back > 0 else 1.0
        pos = mv.position_mm - sign * back
        if self.limits is not None:
            pos = min(max(pos, self.limits[0]), self.limits[1])
        await self._move(pos)

    async def _checkpoint(self) -> None:
        """Between moves: honour a stop that a racing ``wait_for`` swallowed, and a client's pause."""
        if self.control.stop_reason is not None:
            raise asyncio.CancelledError()
        if not self.control.pause_requested:
            return
        await self._pause(self.control.pause_reason or "paused by a client", watch_signal=False)

    async def _pause(self, reason: str, *, watch_signal: bool) -> str:
        """Publish Paused, wait for a resume (or the signal, when watching it), publish Resumed."""
        t = self.clock.now()
        self.control.paused = True
        self.hooks.emit(Paused(run_id=self.run_id, time=t, reason=reason))
        self.hooks.state("paused")
        log.warning("run %s paused: %s", self.run_id, reason)
        try:
            why = await self._wait_resume(watch_signal)
        finally:
            self.control.paused = False
        self.control.pause_requested = False
        self.timing.paused_s += self.clock.now() - t
        self.hooks.emit(Resumed(run_id=self.run_id, time=self.clock.now(), reason=why))
        self.hooks.state("running")
        log.info("run %s resumed: %s", self.run_id, why)
        return why

    async def _wait_resume(self, watch_signal: bool) -> str:
        scale = float(getattr(self.clock, "scale", 1.0))
        poll_real = self.settings.beam_poll_interval_s / scale if scale not in (0.0, float("inf")) else 0.0
        # a lockstep clock moves only when slept on: sleep through the pause so simulated time
        # passes with it (the beam can come back, the environment drifts on)
        lockstep = bool(getattr(self.clock, "lockstep", False))
        while True:
            if await self.control.wait_resumed(timeout=poll_real if (watch_signal or lockstep) else None):
                return self.control.resume_reason or "resumed by a client"
            if poll_real == 0.0 or lockstep:
                await self.clock.sleep(self.settings.beam_poll_interval_s)
            if watch_signal:
                try:
                    probe = await self._call(self.ifm.read(1))
                except DriverError:
                    continue
                if probe.status and not any(s & SIGNAL_BEAM_LOST for s in probe.status):
                    # beam back; readings still flagged (a latched error, a lost count) need a new zero
                    self._count_lost = any(s != 0 for s in probe.status)
                    return "interferometer signal is back"

    async def _capture(self, idx: int, mv: PlannedMove, t_move: float) -> None:
        t_in = self.clock.now()
        attempt = 0
        rezeros = 0
        first_failure: float | None = None
        while True:
            await self._settle()
            t = self.clock.now()
            problem = ""
            window: Window | None = None
            try:
                window = await self._call(capture(self.ifm, self.clock, self.program.capture, self._ch), _capture_bound(self.program.capture))
            except ConnectionLost as exc:
                problem = f"interferometer connection lost: {exc}"
            except (DeviceTimeout, DriverError) as exc:
                problem = f"interferometer error: {exc}"
            self.timing.dwell_s += self.clock.now() - t
            if window is not None:
                if window.signal_ok:
                    break  # journalled with its point, in one write (one fsync per point)
                await self._journal_io(self._journal_window, window, attempt)
                problem = f"interferometer signal lost (status 0x{window.bad_status():x})"
                if window.status[-1] and not window.status[-1] & SIGNAL_BEAM_LOST and rezeros < MAX_REZEROS:
                    # the beam is back but the instrument flags its readings (its count is not to be
                    # trusted after the break): reference again at the datum, approach again, capture
                    rezeros += 1
                    attempt += 1
                    log.warning("run %s: %s at %g mm after a beam break; zeroing again at the datum", self.run_id, problem, mv.position_mm)
                    t_move, t_in = await self._reference_again(idx, mv)
                    first_failure = None
                    continue
            now = self.clock.now()
            first_failure = now if first_failure is None else first_failure
            attempt += 1
            if now - first_failure < self.settings.beam_retry_timeout_s:
                log.warning("run %s: %s at %g mm; retrying the capture", self.run_id, problem, mv.position_mm)
                await self.clock.sleep(self.settings.beam_retry_interval_s)
                continue
            await self._pause(
                f"beam interruption at target {mv.position_mm:g} mm ({mv.direction}): {problem}; "
                f"waiting for the signal or a client's resume",
                watch_signal=True,
            )
            if self._count_lost:
                t_move, t_in = await self._reference_again(idx, mv)
            else:
                # approach the target again from its side: back past it to the overrun side first
                await self._approach_side(idx)
                t_move = self.clock.now()
                await self._move(mv.position_mm)
                t_in = self.clock.now()
            first_failure = None
        try:
            env = await self._call(self.ifm.environment())
            snap = await self._call(self.motion.state())
        except BaseException:
            try:  # the window's readings are kept, as when they were journalled before these reads
                await uncancellable(self._journal_io(self._journal_window, window, attempt))
            except Exception:  # noqa: BLE001 - the first failure is the run's reason
                pass
            raise
        point = self._point(mv, window, env, snap.position_mm, t_move, t_in)
        assert self.journal is not None
        await self._journal_io(self._journal_point, point, env, window, attempt)
        self.done += 1
        self.hooks.emit(PointCaptured(run_id=self.run_id, point=point))
        self._progress()
        self._sync_rows_soon()

    async def _reference_again(self, idx: int, mv: PlannedMove) -> tuple[float, float]:
        """Zero again at the datum (as at the start), then approach the capture from its side."""
        self._count_lost = False
        if self.program.interferometer.zero_at_datum:
            await self._zero_at_datum()
        else:
            clear = getattr(self.ifm, "clear_error", None)
            if clear is not None:
                await self._call(clear())
        await self._approach_side(idx)
        t_move = self.clock.now()
        await self._move(mv.position_mm)
        return t_move, self.clock.now()

    def _journal_window(self, w: Window, attempt: int) -> None:
        assert self.journal is not None
        self.journal.append_samples(self.done, attempt, w.t, w.ch[0], w.ch[1], w.ch[2], w.status)

    def _journal_point(self, point: CapturedPoint, env: EnvReading, w: Window, attempt: int) -> None:
        """The point's window, its environment row and the point, in one thread hop; only the point
        stream is fsynced before it is published (the journal's module doc)."""
        assert self.journal is not None
        self._journal_window(w, attempt)
        self.journal.append_env(env, seq=point.seq)
        self.journal.append_point(point)

    def _sync_rows_soon(self) -> None:
        """fsync the raw-sample and env rows in a worker thread, at most once per ``ROWS_SYNC_S`` real seconds."""
        now = time.monotonic()
        if self.journal is None or now - self._rows_synced < ROWS_SYNC_S:
            return
        self._rows_synced = now
        asyncio.get_running_loop().run_in_executor(None, _sync_quietly, self.journal)

    def _point(self, mv: PlannedMove, w: Window, env: EnvReading, feedback: float, t_move: float, t_in: float) -> CapturedPoint:
        """The raw record of one capture: the channels' statistics, the environment, the times.

        ``actual_mm`` is the reading of the observable channel as the axis counts (datum +
        beam_sign × reading), so the live deviation means what it says; the material
        correction and pitch/yaw are the evaluation's (schemas.tables, evaluation.thermal,
        evaluation.angles), computed once from these readings."""
        ifm = self.program.interferometer
        stats = w.stats()
        datum = self.datum_mm if ifm.zero_at_datum else 0.0
        actual = datum + ifm.beam_sign * stats[self._ch - 1].mean_mm
        return CapturedPoint(
            seq=self.done,
            target_index=int(mv.target_index),
            target_mm=mv.position_mm,
            run=int(mv.run),
            direction=mv.direction,
            actual_mm=actual,
            deviation_um=(actual - mv.position_mm) * 1000.0,
            channels=stats,
            feedback_mm=feedback,
            env=env,
            t_move_start=t_move,
            t_in_position=t_in,
            t_capture=self.clock.now(),
            stable=w.stable,
        )

    def _progress(self) -> None:
        now = self.clock.now()
        elapsed = now - self._t0
        this_session = self.done - self._done_at_start
        eta = None
        if this_session > 0:
            eta = (elapsed - self.timing.paused_s) / this_session * (self.total - self.done)
        self.hooks.emit(Progress(run_id=self.run_id, time=now, points_done=self.done, points_total=self.total, elapsed_s=elapsed, eta_s=eta))
        self.hooks.progress(self.done, self.total)

    async def _finish_motion(self) -> None:
        """A lockstep simulator: let a move the run leaves behind (link lost, hung) end before the stop."""
        finish = getattr(self.motion, "finish_motion", None)
        if finish is None:
            return
        try:
            await asyncio.wait_for(finish(), self.settings.halt_timeout_s)
        except (DriverError, asyncio.TimeoutError, OSError):
            pass

    async def _halt(self) -> None:
        try:
            await asyncio.wait_for(asyncio.shield(self.motion.halt()), self.settings.halt_timeout_s)
        except (DriverError, asyncio.TimeoutError, OSError) as exc:
            log.warning("halt of axis %s failed: %s", self.program.axis, _reason(exc))
        except asyncio.CancelledError:
            pass


async def bounded_call(coro, clock: Clock, command_timeout_s: float, clock_timeout_s: float = 0.0):
    """A driver call bounded in real time, so a hung device fails the run instead of stalling it.

    ``clock_timeout_s`` (clock seconds, e.g. a long move) is turned into real seconds by the
    clock's time scale and added to ``command_timeout_s`` (real seconds).

    The call runs in the caller's task under ``asyncio.timeout`` (Python 3.11,
    https://docs.python.org/3/library/asyncio-task.html#asyncio.timeout), not in a task of
    its own as ``wait_for`` runs it: no task, no extra loop iteration to start it and one
    to hand back its result — a captured point makes five such calls (issue 16 goal 1).
    A cancel of the caller reaches the call the same way; only the timeout's own cancel
    becomes :class:`DeviceTimeout`.
    """
    scale = float(getattr(clock, "scale", 1.0))
    real = clock_timeout_s / scale if 0.0 < scale < float("inf") else 0.0
    limit = real + command_timeout_s
    try:
        async with asyncio.timeout(limit):
            return await coro
    except TimeoutError:
        raise DeviceTimeout(f"device did not answer within {limit:.3g} s (hung?)") from None


def move_timeout(m, distance: float, floor_s: float) -> float:
    """Clock seconds a move of ``distance`` mm may take with motion ``m``: 3× its jerk-limited duration + 10 s."""
    t = distance / m.velocity_mm_s + 2 * m.velocity_mm_s / m.acceleration_mm_s2 + 2 * m.acceleration_mm_s2 / m.jerk_mm_s3
    return max(3.0 * t + 10.0, floor_s)


def _sync_quietly(journal: RunJournal) -> None:
    try:
        journal.sync_rows()
    except OSError as exc:  # the next point's write says it to the run; this one is only logged
        log.warning("cannot sync the raw rows of run journal %s: %s", journal.dir, exc)


def _capture_bound(cap) -> float:
    timeout = getattr(cap, "timeout_s", 0.0)
    return capture_duration_s(cap) + timeout + 1.0


def _reason(exc: BaseException) -> str:
    text = str(exc) or type(exc).__name__
    if isinstance(exc, ConnectionLost) and "connection" not in text.lower():
        return f"connection lost: {text}"
    if isinstance(exc, MotionFault) and "fault" not in text.lower():
        return f"motion fault: {text}"
    if isinstance(exc, DeviceTimeout) and "time" not in text.lower():
        return f"timeout: {text}"
    return text


#: public names for the other sequences (the error-map check)
capture_bound = _capture_bound
failure_reason = _reason
