"""A simulated 200 mm linear-motor axis under an ACS-like controller, with the errors worth calibrating.

Two coordinates: *machine* (where the motor/encoder really is, mm along the rail)
and *user* (what the controller reports: machine minus the home origin, minus the
active error-map correction). The controller closes its loop on the encoder, so the
errors below are invisible to it and only the interferometer sees them:

- scale error (ppm) and thermal expansion of the scale (ppm/K × (T_material − 20 °C))
- a periodic error (the scale/pitch cycle) and a slow bow over the travel
- backlash-like lost motion between the motor/encoder and the carriage's functional
  point, growing along the travel — a reversal value of about −8 µm
- a random offset per approach (repeatability), drawn from the seed and approach count
- a slow drift over time
- pitch and yaw (µrad) varying along the travel, plus dynamic pitch under acceleration,
  which the interferometer turns into Abbe errors

Dynamics: jerk-limited profiles (``profile.py``), following error proportional to
velocity and acceleration, a damped oscillation after the profile ends, and the
controller's in-position window. Everything is history: commands append segments
that start at ``clock.now()``, so any past instant can be evaluated exactly and the
result depends only on the seed and the commands.
"""

from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from axiscal.daemon.clock import Clock, WallClock
from axiscal.daemon.motion import Fault, MotorStatus
from axiscal.daemon.sim_model import AxisModel

from . import noise
from .errors import (
    E_DISABLED,
    E_FAULTED,
    E_HARD_LEFT,
    E_HARD_RIGHT,
    E_MAP,
    E_RANGE,
    E_SOFT_LEFT,
    E_SOFT_RIGHT,
    SimCommandError,
)
from .profile import Pieces, hold, point_to_point, stop

__all__ = ["AxisModel", "SimAxis", "SimCommandError", "CarriageState"]

#: A limit switch stays pressed this far inside its trip point (the motor stops on it).
_SWITCH_MM = 0.05


class CarriageState(NamedTuple):
    """The carriage's functional point as an interferometer sees it (machine mm) and its angles."""

    position_mm: np.ndarray
    pitch_urad: np.ndarray
    yaw_urad: np.ndarray


@dataclass(frozen=True, slots=True)
class _Map:
    positions: np.ndarray
    corrections: np.ndarray  # as uploaded (mm)
    gain: float = 1.0  # how the controller applies them (AxisModel.error_map_sign × error_map_scale)

    def __call__(self, u):
        return self.gain * np.interp(u, self.positions, self.corrections)


@dataclass(slots=True)
class _Segment:
    t0: float
    pieces: Pieces  # machine coordinates of the reference (motor command)
    enabled: bool
    origin: float  # machine position of user 0
    cmap: _Map | None  # error map active for this segment
    target_u: float | None  # user target the in-position check refers to
    settle_amp: float  # mm, amplitude of the post-profile oscillation
    c0: float  # lost-motion carriage position at t0 (machine)
    rep0: float  # random approach offset at t0 (mm)
    rep1: float  # random approach offset after this move (mm)
    moving: bool  # a profile runs in this segment
    t_settled: float = math.inf  # absolute time MST bit 4 comes on

    @property
    def t_end(self) -> float:
        return self.t0 + self.pieces.duration


@dataclass(order=True, slots=True)
class _Event:
    t: float
    seq: int
    kind: str = field(compare=False)
    data: object = field(compare=False, default=None)


class _Eval(NamedTuple):
    ref: np.ndarray  # machine reference (RPOS before coordinate transform)
    vel: np.ndarray
    acc: np.ndarray
    motor: np.ndarray  # machine encoder position (reference + following error + oscillation + jitter)
    motor_vel: np.ndarray
    play: np.ndarray  # lost-motion carriage position relative to the reference
    rep: np.ndarray


class SimAxis:
    """One simulated axis; every command takes effect at ``clock.now()``.

    Refusals raise :class:`SimCommandError` with a controller-style code. State queries
    (``feedback_mm``, ``status``…) evaluate the recorded history at now; ``carriage(t)``
    gives what an interferometer sees at any past instant (vectorised over ``t``).
    """

    HISTORY_S = 1800.0

    def __init__(self, model: AxisModel | None = None, clock: Clock | None = None, seed: int = 0, index: int = 0, environment=None):
        self.model = model or AxisModel()
        self.clock = clock or WallClock()
        self.seed = int(seed)
        self.index = int(index)
        if environment is None:
            from .environment import SimEnvironment

            environment = SimEnvironment(self.clock, seed)
        self.environment = environment
        m = self.model
        self._lock = threading.RLock()
        self._t_origin = self.clock.now()
        self._vel = m.velocity_mm_s
        self._acc = m.acceleration_mm_s2
        self._dec = m.deceleration_mm_s2
        self._jerk = m.jerk_mm_s3
        self._soft = (float(m.soft_limits_mm[0]), float(m.soft_limits_mm[1]))
        self._faults = Fault(0)
        self._homed = False
        self._homing = False
        self._origin = m.start_mm
        self._map: _Map | None = None
        self._map_on = False
        self._approaches = 0
        self._events: list[_Event] = []
        self._event_seq = 0
        self.hung = False
        self._memo: tuple | None = None
        self._memo1: tuple | None = None  # the same for _eval1
        self._version = 0  # bumped on every history change (invalidates the memo)
        self._t0_cache: tuple[int, np.ndarray] = (-1, np.zeros(0))
        first = _Segment(
            t0=self._t_origin - 1.0, pieces=hold(m.start_mm), enabled=False, origin=self._origin, cmap=None,
            target_u=None, settle_amp=0.0, c0=m.start_mm, rep0=0.0, rep1=0.0, moving=False,
        )
        self._segs: list[_Segment] = [first]
        self._t0s: list[float] = [first.t0]

    # ------------------------------------------------------------------ parameters
    @property
    def velocity(self) -> float:
        return self._vel

    @property
    def acceleration(self) -> float:
        return self._acc

    @property
    def deceleration(self) -> float:
        return self._dec

    @property
    def jerk(self) -> float:
        return self._jerk

    def _check(self, name: str, v: float, vmax: float) -> float:
        v = float(v)
        if not (v > 0 and math.isfinite(v) and v <= vmax):
            raise SimCommandError(E_RANGE, f"{name}={v:g} is out of range (0, {vmax:g}]")
        return v

    def set_velocity(self, v: float) -> None:
        self._vel = self._check("VEL", v, self.model.max_velocity_mm_s)

    def set_acceleration(self, a: float) -> None:
        self._acc = self._check("ACC", a, self.model.max_acceleration_mm_s2)

    def set_deceleration(self, d: float) -> None:
        self._dec = self._check("DEC", d, self.model.max_acceleration_mm_s2)

    def set_jerk(self, j: float) -> None:
        self._jerk = self._check("JERK", j, self.model.max_jerk_mm_s3)

    @property
    def soft_limits(self) -> tuple[float, float]:
        return self._soft

    def set_soft_limits(self, left: float, right: float) -> None:
        left, right = float(left), float(right)
        if not left < right:
            raise SimCommandError(E_RANGE, f"left soft limit {left:g} must be below the right one {right:g}")
        self._soft = (left, right)

    @property
    def hard_limits(self) -> tuple[float, float]:
        """Limit switches in user coordinates (they are fixed in machine coordinates)."""
        o = self._origin
        return (self.model.hard_limits_mm[0] - o, self.model.hard_limits_mm[1] - o)

    @property
    def in_position_window(self) -> float:
        return self.model.in_position_window_mm

    @property
    def homed(self) -> bool:
        with self._lock:
            self._sync()
            return self._homed

    @property
    def homing(self) -> bool:
        with self._lock:
            self._sync()
            return self._homing

    # ------------------------------------------------------------------ evaluation
    def _seg_index(self, t: np.ndarray) -> np.ndarray:
        if self._t0_cache[0] != self._version:
            self._t0_cache = (self._version, np.asarray(self._t0s))
        return np.clip(np.searchsorted(self._t0_cache[1], t, side="right") - 1, 0, len(self._segs) - 1)

    def _eval(self, t) -> _Eval:
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        if t.size == 1:
            # a status poll asks for the same instant several times: evaluate once per history state
            key = (float(t[0]), self._version)
            if self._memo is not None and self._memo[0] == key:
                return self._memo[1]
            out = _Eval(*(np.full(t.shape, v) for v in self._eval1(float(t[0]))))
            self._memo = (key, out)
            return out
        return self._eval_many(t)

    def _seg1(self, t: float) -> _Segment:
        return self._segs[min(max(bisect.bisect_right(self._t0s, t) - 1, 0), len(self._segs) - 1)]

    def _eval1(self, t: float) -> tuple[float, float, float, float, float, float, float]:
        """:meth:`_eval_many` at one instant, on floats (issue 16: numpy on a scalar costs tens of µs).

        The same operations in the same order, so the same IEEE results bit for bit; exp/sin/cos
        are numpy's ufuncs on a float (the vector loop's values), the noise :func:`noise.normal1`.
        """
        key = (t, self._version)
        if self._memo1 is not None and self._memo1[0] == key:
            return self._memo1[1]
        s = self._seg1(t)
        m = self.model
        tau = t - s.t0
        ref, vel, acc = s.pieces.evaluate1(tau)
        if s.enabled:
            w = 2 * np.pi * m.settle_frequency_hz
            zeta = m.settle_damping
            sig = zeta * w
            wd = w * math.sqrt(max(1e-9, 1 - zeta * zeta))
            fe = -(m.following_kv_s * vel + m.following_ka_s2 * acc)
            after = tau - s.pieces.duration
            if after > 0:
                env = s.settle_amp * float(np.exp(-sig * after))
                osc = env * float(np.sin(wd * after))
                oscv = env * (wd * float(np.cos(wd * after)) - sig * float(np.sin(wd * after)))
            else:
                osc = oscv = 0.0
            k = math.floor((t - self._t_origin) * 20000.0)  # counted from the start: same in every session
            jit = m.servo_jitter_um * 1e-3 * noise.normal1(self.seed, noise.STREAM_JITTER + 100 * self.index, k)
            motor = ref + fe + osc + jit
            mvel = vel + oscv
        else:
            motor, mvel = ref, 0.0
        b = float(m.backlash_mm(ref))
        play = min(max(s.c0, ref - b / 2), ref + b / 2) - ref
        span = abs(s.pieces.end - s.pieces.start)
        prog = min(max(abs(ref - s.pieces.start) / span, 0.0), 1.0) if span > 0 and s.rep1 != s.rep0 else 1.0
        rep = s.rep0 + (s.rep1 - s.rep0) * prog
        out = (ref, vel, acc, motor, mvel, play, rep)
        self._memo1 = (key, out)
        return out

    def _to_user1(self, machine: float, t: float) -> float:
        s = self._seg1(t)
        x = machine - s.origin
        return float(x - (s.cmap(x) if s.cmap is not None else 0.0))

    def _eval_many(self, t: np.ndarray) -> _Eval:
        idx = self._seg_index(t)
        out = [np.empty_like(t) for _ in range(7)]
        m = self.model
        w = 2 * np.pi * m.settle_frequency_hz
        zeta = m.settle_damping
        sig = zeta * w
        wd = w * math.sqrt(max(1e-9, 1 - zeta * zeta))
        for i in np.unique(idx):
            s = self._segs[int(i)]
            sel = idx == i
            tau = t[sel] - s.t0
            ref, vel, acc = s.pieces.evaluate(tau)
            if s.enabled:
                fe = -(m.following_kv_s * vel + m.following_ka_s2 * acc)
                after = tau - s.pieces.duration
                on = after > 0
                env = np.where(on, s.settle_amp * np.exp(-sig * np.clip(after, 0, None)), 0.0)
                osc = env * np.sin(wd * np.clip(after, 0, None))
                oscv = env * (wd * np.cos(wd * np.clip(after, 0, None)) - sig * np.sin(wd * np.clip(after, 0, None)))
                k = np.floor((t[sel] - self._t_origin) * 20000.0).astype(np.int64)  # counted from the start: same in every session
                jit = m.servo_jitter_um * 1e-3 * noise.normal(self.seed, noise.STREAM_JITTER + 100 * self.index, k)
                motor = ref + fe + osc + jit
                mvel = vel + oscv
            else:
                motor = ref.copy()
                mvel = np.zeros_like(ref)
            b = m.backlash_mm(ref)
            play = np.clip(s.c0, ref - b / 2, ref + b / 2) - ref
            span = abs(s.pieces.end - s.pieces.start)
            if span > 0 and s.rep1 != s.rep0:
                prog = np.clip(np.abs(ref - s.pieces.start) / span, 0.0, 1.0)
            else:
                prog = np.ones_like(ref)
            rep = s.rep0 + (s.rep1 - s.rep0) * prog
            for arr, val in zip(out, (ref, vel, acc, motor, mvel, play, rep)):
                arr[sel] = val
        return _Eval(*out)

    def _to_user(self, machine: np.ndarray, t: np.ndarray) -> np.ndarray:
        idx = self._seg_index(np.atleast_1d(t))
        u = np.empty_like(machine)
        for i in np.unique(idx):
            s = self._segs[int(i)]
            sel = idx == i
            x = machine[sel] - s.origin
            u[sel] = x - (s.cmap(x) if s.cmap is not None else 0.0)
        return u

    def _motor_target(self, u: float) -> float:
        """Machine position the controller commands for user target ``u`` (error map added)."""
        corr = float(self._map(u)) if (self._map is not None and self._map_on) else 0.0
        return self._origin + u + corr

    def _now(self) -> float:
        t = self.clock.now()
        self._sync(t)
        return t

    # ------------------------------------------------------------------ events
    def _push_event(self, t: float, kind: str, data=None) -> None:
        self._event_seq += 1
        self._events.append(_Event(t, self._event_seq, kind, data))
        self._events.sort()

    def _drop_events(self, *kinds: str) -> None:
        self._events = [e for e in self._events if e.kind not in kinds]

    def _sync(self, now: float | None = None) -> None:
        now = self.clock.now() if now is None else now
        while self._events and self._events[0].t <= now:
            ev = self._events.pop(0)
            self._apply_event(ev)

    def _apply_event(self, ev: _Event) -> None:
        if ev.kind == "hard_limit":
            self._freeze(ev.t, disable=True)
            self._faults |= ev.data
            self._drop_events("home_done", "hard_limit")
            self._homing = False
        elif ev.kind == "drive_fault":
            self._freeze(ev.t, disable=True)
            self._faults |= Fault.DRIVE_ALARM
            self._drop_events("home_done", "hard_limit")
            self._homing = False
        elif ev.kind == "position_error":
            self._freeze(ev.t, disable=True)
            self._faults |= Fault.CRITICAL_POSITION_ERROR
            self._drop_events("home_done", "hard_limit")
            self._homing = False
        elif ev.kind == "home_done":
            last = self._segs[-1]
            self._origin = self.model.home_mm
            self._homed = True
            self._homing = False
            # Coordinates switch at this instant: a new hold segment carries the new origin.
            ev_state = self._eval(ev.t)
            seg = _Segment(
                t0=ev.t, pieces=hold(float(ev_state.ref[0])), enabled=last.enabled, origin=self._origin, cmap=self._active_map(),
                target_u=float(ev_state.ref[0]) - self._origin, settle_amp=0.0, c0=float(ev_state.ref[0] + ev_state.play[0]),
                rep0=float(ev_state.rep[0]), rep1=float(ev_state.rep[0]), moving=False, t_settled=ev.t,
            )
            self._append(seg)

    def _append(self, seg: _Segment) -> None:
        # A command at t replaces any segment starting later (none normally; guards against clock jitter).
        while len(self._segs) > 1 and self._segs[-1].t0 > seg.t0:
            self._segs.pop()
            self._t0s.pop()
            self._events = [e for e in self._events if not (e.kind in ("hard_limit", "position_error") and e.t > seg.t0)]
        self._segs.append(seg)
        self._t0s.append(seg.t0)
        self._version += 1
        horizon = seg.t0 - self.HISTORY_S
        while len(self._segs) > 2 and self._segs[1].t0 < horizon:
            self._segs.pop(0)
            self._t0s.pop(0)
        self._version += 1

    def _active_map(self) -> _Map | None:
        return self._map if self._map_on else None

    def _state_at(self, t: float) -> tuple[float, float, float, float, float]:
        """(reference, velocity, motor, lost-motion carriage, approach offset) at t."""
        ref, vel, _, motor, _, play, rep = self._eval1(float(t))
        return ref, vel, motor, ref + play, rep

    def _freeze(self, t: float, disable: bool) -> None:
        ref, _, motor, c, rep = self._state_at(t)
        last = self._segs[-1]
        enabled = last.enabled and not disable
        p = motor if not enabled else ref
        seg = _Segment(
            t0=t, pieces=hold(p), enabled=enabled, origin=self._origin, cmap=self._active_map(),
            target_u=p - self._origin, settle_amp=0.0, c0=c + (p - ref), rep0=rep, rep1=rep, moving=False, t_settled=t,
        )
        self._append(seg)

    def _start_profile(self, t: float, target_machine: float, target_u: float | None, vel: float, new_approach: bool) -> None:
        ref, v, _, c, rep = self._state_at(t)
        m = self.model
        if abs(v) > 1e-9:
            # Moving: stop first (the move after it starts from rest) so each segment is monotonic.
            sp = stop(ref, v, self._dec, self._jerk)
            seg = _Segment(t0=t, pieces=sp, enabled=True, origin=self._origin, cmap=self._active_map(), target_u=None,
                           settle_amp=0.0, c0=c, rep0=rep, rep1=rep, moving=True)
            self._append(seg)
            self._check_hard_limits(seg)
            t = seg.t_end
            ref, _, _, c, rep = self._state_at(t)
        pieces = point_to_point(ref, target_machine, vel, self._acc, self._dec, self._jerk)
        rep1 = rep
        if new_approach:
            self._approaches += 1
            rep1 = m.repeatability_um * 1e-3 * noise.normal1(self.seed, noise.STREAM_APPROACH + 100 * self.index, self._approaches)
        _, amax = pieces.max_abs() if pieces.duration > 0 else (0.0, 0.0)
        amp = m.settle_amplitude_um_per_m_s2 * 1e-3 * (amax * 1e-3)
        seg = _Segment(t0=t, pieces=pieces, enabled=True, origin=self._origin, cmap=self._active_map(), target_u=target_u,
                       settle_amp=amp, c0=c, rep0=rep, rep1=rep1, moving=pieces.duration > 0)
        seg.t_settled = seg.t_end + self._settle_duration(amp)
        self._append(seg)
        self._check_hard_limits(seg)
        fe_max = m.following_kv_s * self._vel + m.following_ka_s2 * amax
        if fe_max > m.position_error_limit_mm:
            self._push_event(t + pieces.duration / 4, "position_error")

    def _settle_duration(self, amp: float) -> float:
        m = self.model
        sig = m.settle_damping * 2 * np.pi * m.settle_frequency_hz
        tol = 0.25 * m.in_position_window_mm
        extra = math.log(amp / tol) / sig if amp > tol else 0.0
        return extra + m.settle_time_s

    def _check_hard_limits(self, seg: _Segment) -> None:
        lo, hi = self.model.hard_limits_mm
        p1 = seg.pieces.end
        for bound, bit, crossed in ((hi, Fault.RIGHT_LIMIT, p1 > hi), (lo, Fault.LEFT_LIMIT, p1 < lo)):
            if not crossed:
                continue
            a, b = 0.0, seg.pieces.duration
            for _ in range(60):
                mid = (a + b) / 2
                pm = float(seg.pieces.evaluate(mid)[0][0])
                if (pm > bound) if bit == Fault.RIGHT_LIMIT else (pm < bound):
                    b = mid
                else:
                    a = mid
            self._push_event(seg.t0 + b, "hard_limit", bit)

    # ------------------------------------------------------------------ commands
    def enable(self) -> None:
        with self._lock:
            t = self._now()
            if self._faults & (Fault.DRIVE_ALARM | Fault.CRITICAL_POSITION_ERROR | Fault.POSITION_ERROR):
                raise SimCommandError(E_FAULTED, f"cannot enable: {', '.join(self._faults.names())}")
            last = self._segs[-1]
            if last.enabled:
                return
            ref, _, motor, c, rep = self._state_at(t)
            self._append(_Segment(t0=t, pieces=hold(motor), enabled=True, origin=self._origin, cmap=self._active_map(),
                                  target_u=self._to_user1(motor, t), settle_amp=0.0,
                                  c0=c, rep0=rep, rep1=rep, moving=False, t_settled=t + self.model.settle_time_s))

    def disable(self) -> None:
        with self._lock:
            t = self._now()
            if self._segs[-1].enabled:
                self._drop_events("home_done", "hard_limit", "position_error")
                self._homing = False
                self._freeze(t, disable=True)

    def kill(self) -> None:
        """Stop at once and disable (the controller's KILL with an immediate stop)."""
        self.disable()

    def halt(self) -> None:
        """Decelerate to rest with the deceleration and jerk; the axis stays enabled."""
        with self._lock:
            t = self._now()
            last = self._segs[-1]
            if not last.enabled or t >= last.t_end:
                return
            self._drop_events("home_done", "hard_limit", "position_error")
            self._homing = False
            ref, v, _, c, rep = self._state_at(t)
            sp = stop(ref, v, self._dec, self._jerk)
            _, amax = sp.max_abs() if sp.duration > 0 else (0.0, 0.0)
            amp = self.model.settle_amplitude_um_per_m_s2 * 1e-6 * amax
            seg = _Segment(t0=t, pieces=sp, enabled=True, origin=self._origin, cmap=self._active_map(),
                           target_u=sp.end - self._origin, settle_amp=amp, c0=c, rep0=rep, rep1=rep, moving=sp.duration > 0)
            seg.t_settled = seg.t_end + self._settle_duration(amp)
            self._append(seg)
            self._check_hard_limits(seg)

    def clear_faults(self) -> None:
        """FCLEAR: clears latched faults; a limit switch still pressed stays active."""
        with self._lock:
            t = self._now()
            self._faults = Fault(0)
            x = self._state_at(t)[2]
            lo, hi = self.model.hard_limits_mm
            if x >= hi - _SWITCH_MM:
                self._faults |= Fault.RIGHT_LIMIT
            if x <= lo + _SWITCH_MM:
                self._faults |= Fault.LEFT_LIMIT

    def _refuse_if_cannot_move(self, direction: float) -> None:
        if not self._segs[-1].enabled:
            raise SimCommandError(E_DISABLED)
        f = self._faults
        if f & (Fault.DRIVE_ALARM | Fault.CRITICAL_POSITION_ERROR | Fault.POSITION_ERROR):
            raise SimCommandError(E_FAULTED, f"motor fault active: {', '.join(f.names())}")
        if direction > 0 and Fault.RIGHT_LIMIT in f:
            raise SimCommandError(E_HARD_RIGHT)
        if direction < 0 and Fault.LEFT_LIMIT in f:
            raise SimCommandError(E_HARD_LEFT)

    def move_to(self, target_mm: float) -> None:
        """PTP: absolute move in user coordinates; refused (and SRL/SLL set) beyond the soft limits."""
        with self._lock:
            t = self._now()
            target = float(target_mm)
            if not math.isfinite(target):
                raise SimCommandError(E_RANGE, f"target {target_mm!r} is not a number")
            here = self._to_user1(self._state_at(t)[0], t)
            self._refuse_if_cannot_move(target - here)
            left, right = self._soft
            if target > right:
                self._faults |= Fault.SOFT_RIGHT_LIMIT
                raise SimCommandError(E_SOFT_RIGHT, f"target {target:g} is beyond the right software limit {right:g}")
            if target < left:
                self._faults |= Fault.SOFT_LEFT_LIMIT
                raise SimCommandError(E_SOFT_LEFT, f"target {target:g} is beyond the left software limit {left:g}")
            self._faults &= ~(Fault.SOFT_LEFT_LIMIT | Fault.SOFT_RIGHT_LIMIT)
            if self._homing:  # a move aborts the homing routine, as a new PTP aborts the buffer's motion
                self._homing = False
                self._drop_events("home_done")
            self._start_profile(t, self._motor_target(target), target, self._vel, new_approach=True)

    def move_by(self, delta_mm: float) -> None:
        """PTP/r: relative to the current commanded position."""
        with self._lock:
            self.move_to(self.reference_mm() + float(delta_mm))

    def home(self, velocity_mm_s: float | None = None) -> None:
        """Start homing: move to the home index at homing speed (``velocity_mm_s`` or the model's), dwell, then user 0 = index."""
        with self._lock:
            t = self._now()
            self._refuse_if_cannot_move(0.0)
            self._homing = True
            self._homed = False
            self._drop_events("home_done")
            vel = self.model.home_velocity_mm_s if velocity_mm_s is None else float(velocity_mm_s)
            self._start_profile(t, self.model.home_mm, None, vel, new_approach=True)
            seg = self._segs[-1]
            self._push_event(seg.t_settled + self.model.home_dwell_s, "home_done")

    def set_error_map(self, base_mm: float, step_mm: float, corrections_mm) -> None:
        """ERRORMAP1D: equidistant corrections (mm) added to the command at base + k·step."""
        corr = np.asarray(corrections_mm, dtype=np.float64).ravel()
        if corr.size < 2 or not (step_mm > 0) or not np.all(np.isfinite(corr)):
            raise SimCommandError(E_MAP, "an error map needs ≥ 2 finite corrections and a positive step")
        if np.max(np.abs(corr)) > 1.0:
            raise SimCommandError(E_MAP, "error map corrections above 1 mm are refused")
        with self._lock:
            self._now()
            gain = float(self.model.error_map_sign) * float(self.model.error_map_scale)
            self._map = _Map(positions=float(base_mm) + float(step_mm) * np.arange(corr.size), corrections=corr, gain=gain)
            if self._map_on:
                self._retarget()

    def set_error_map_enabled(self, enabled: bool) -> None:
        with self._lock:
            self._now()
            if self._map is None and enabled:
                raise SimCommandError(E_MAP, "no error map defined")
            changed = bool(enabled) != self._map_on
            self._map_on = bool(enabled)
            if changed:
                self._retarget()

    @property
    def error_map_enabled(self) -> bool:
        return self._map_on

    @property
    def error_map(self) -> tuple[np.ndarray, np.ndarray] | None:
        return None if self._map is None else (self._map.positions.copy(), self._map.corrections.copy())

    def _retarget(self) -> None:
        """After a map change the servo pulls the motor to where the new map puts the held target."""
        t = self.clock.now()
        last = self._segs[-1]
        if not last.enabled or t < last.t_end or last.target_u is None:
            # Disabled or moving: the change applies from the next command; readings follow the new map.
            ref, _, motor, c, rep = self._state_at(t)
            if not last.enabled:
                self._append(_Segment(t0=t, pieces=hold(motor), enabled=False, origin=self._origin, cmap=self._active_map(),
                                      target_u=None, settle_amp=0.0, c0=c, rep0=rep, rep1=rep, moving=False, t_settled=t))
            return
        self._start_profile(t, self._motor_target(last.target_u), last.target_u, self._vel, new_approach=False)

    # ------------------------------------------------------------------ fault injection
    def inject_drive_fault(self, at: float | None = None, after_s: float | None = None) -> None:
        """A drive alarm at ``at`` (absolute) or ``after_s`` from now: the axis stops and disables."""
        with self._lock:
            t = self._now()
            when = at if at is not None else t + (after_s or 0.0)
            self._push_event(max(when, t), "drive_fault")
            self._sync(t)

    def inject_hang(self, hung: bool = True) -> None:
        """Mark the controller as not answering (emulators and drivers consult ``hung``)."""
        self.hung = hung

    # ------------------------------------------------------------------ state
    def feedback_mm(self) -> float:
        """FPOS: the encoder in user coordinates (following error, settling, noise included)."""
        with self._lock:
            t = self._now()
            motor = self._eval1(t)[3]
            k = int(math.floor((t - self._t_origin) * 20000.0))
            enc = self.model.encoder_noise_um * 1e-3 * noise.normal1(self.seed, noise.STREAM_ENCODER + 100 * self.index, k)
            return self._to_user1(motor, t) + enc

    def reference_mm(self) -> float:
        """RPOS: the commanded position in user coordinates."""
        with self._lock:
            t = self._now()
            return self._to_user1(self._eval1(t)[0], t)

    def velocity_mm_s(self) -> float:
        with self._lock:
            t = self._now()
            return self._eval1(t)[4]

    def faults(self) -> Fault:
        with self._lock:
            self._now()
            return self._faults

    def status(self) -> MotorStatus:
        with self._lock:
            t = self._now()
            s = self._segs[-1]
            st = MotorStatus(0)
            if not s.enabled:
                return st
            st |= MotorStatus.ENABLED
            if s.moving and t < s.t_end:
                st |= MotorStatus.MOVING
                if abs(self._eval1(t)[2]) > 1e-9:
                    st |= MotorStatus.ACCELERATING
            elif t >= s.t_settled and not self._homing:
                target = s.target_u
                if target is None or abs(self.feedback_mm() - target) < self.model.in_position_window_mm:
                    st |= MotorStatus.IN_POSITION
            return st

    def enabled(self) -> bool:
        return MotorStatus.ENABLED in self.status()

    def motion_poll(self) -> tuple[Fault, bool, bool]:
        """(faults, enabled, in position) at now, as :meth:`faults` and :meth:`status` say them.

        A mover's poll: while the profile runs or the servo settles nothing is evaluated
        (``status`` cannot say IN_POSITION before ``t_settled``), so a poll costs
        microseconds; from ``t_settled`` on it is ``status()`` itself.
        """
        with self._lock:
            t = self._now()
            s = self._segs[-1]
            if not s.enabled:
                return self._faults, False, False
            if (s.moving and t < s.t_end) or t < s.t_settled or self._homing:
                return self._faults, True, False
            return self._faults, True, MotorStatus.IN_POSITION in self.status()

    def next_change_s(self) -> float:
        """Simulated seconds until the status may next change (a poller's useful sleep)."""
        with self._lock:
            t = self._now()
            future = [c - t for c in self.change_times() if c > t]
            return min(future) if future else math.inf

    def change_times(self) -> list[float]:
        """The instants :meth:`next_change_s` counts from (scheduled events, the profile's end,
        settled), absolute; as long as no command comes, the same list at every later instant."""
        s = self._segs[-1]
        cands = [e.t for e in self._events]
        if s.moving:
            cands.append(s.t_end)
        cands.append(s.t_settled)
        return cands

    def quiet_until(self) -> float:
        """The first instant :meth:`motion_poll` may answer other than it does now, unless a command
        comes first: the next scheduled event (a fault, a limit, the end of homing) or, while the
        profile runs or the servo settles, ``t_settled``. Now, once settled (then ``status`` decides)."""
        with self._lock:
            t = self._now()
            s = self._segs[-1]
            first_event = min((e.t for e in self._events), default=math.inf)
            if not s.enabled:
                return t
            if self._homing:
                return first_event
            if (s.moving and t < s.t_end) or t < s.t_settled:
                return min(first_event, max(s.t_end if s.moving else -math.inf, s.t_settled))
            return t

    def carriage(self, t=None) -> CarriageState:
        """Where the carriage's functional point really is (machine mm) and its pitch/yaw, at ``t``."""
        with self._lock:
            now = self._now()
            tt = np.atleast_1d(np.asarray(now if t is None else t, dtype=np.float64))
            e = self._eval(tt)
            m = self.model
            temp = self.environment.material_temp_c(tt)
            x = e.motor
            pos = (
                x
                + e.play
                + e.rep
                + m.geometric_error_mm(x, temp)
                + m.drift_um_per_hour * 1e-3 * (tt - self._t_origin) / 3600.0
            )
            return CarriageState(pos, m.pitch_urad(x, e.acc), m.yaw_urad(x))

    def carriage1(self, t: float) -> tuple[float, float, float]:
        """:meth:`carriage` at one instant, as floats (position mm, pitch µrad, yaw µrad): the same
        operations on :meth:`_eval1`'s floats, the model's formulas called with them (numpy's
        ufuncs on a float give the vector loop's values, bit for bit; tests/daemon/test_sim_read1.py)."""
        with self._lock:
            self._now()
            _, _, acc, x, _, play, rep = self._eval1(float(t))
            m = self.model
            temp = self.environment.material_temp_c(t)
            pos = (
                x
                + play
                + rep
                + float(m.geometric_error_mm(x, temp)[0])
                + m.drift_um_per_hour * 1e-3 * (t - self._t_origin) / 3600.0
            )
            return pos, float(m.pitch_urad(x, acc)), float(m.yaw_urad(x))

    def machine_position(self, t=None) -> np.ndarray:
        """Encoder position in machine coordinates (no errors): the controller's own idea of the axis."""
        with self._lock:
            now = self._now()
            tt = np.atleast_1d(np.asarray(now if t is None else t, dtype=np.float64))
            return self._eval(tt).motor
