"""A triple-beam laser interferometer (SIOS SP 2000 TR style) looking at a simulated axis.

Channel 2 runs on the metrology line; channels 1 and 3 are offset by the pitch and
yaw baselines, so (ch1 − ch2)/baseline is the pitch and (ch3 − ch2)/baseline the yaw.
The metrology line itself sits ``abbe_vertical_mm``/``abbe_horizontal_mm`` away from the
axis' functional point, so pitch and yaw add Abbe errors to every channel, each by a
different amount.

Samples live on a fixed grid ``t_k = k / sample_rate_hz`` (absolute time); the value
at index k depends only on the seed, k − k₀ (k₀ the grid index of the whole second the
instrument was created in) and the physical state at ``t_k``, so any block can be
recomputed and two sessions with the same seed and the same commands agree exactly.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from axiscal.daemon.clock import Clock
from axiscal.schemas import DeviceIdentity, EnvReading
from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST, SIGNAL_INVALID, SIGNAL_OK

from . import noise
from .axis import SimAxis
from .environment import SimEnvironment


@dataclass(frozen=True, slots=True)
class SampleBlock:
    """Samples on the grid: index, time, three channels (mm) and the signal status word."""

    k: np.ndarray
    t: np.ndarray
    ch1: np.ndarray
    ch2: np.ndarray
    ch3: np.ndarray
    status: np.ndarray

    def __iter__(self):
        # unpack as (t, ch1, ch2, ch3, status)
        return iter((self.t, self.ch1, self.ch2, self.ch3, self.status))

    def __len__(self) -> int:
        return int(self.k.size)


@dataclass(frozen=True, slots=True)
class _Window:
    t0: float
    t1: float
    channels: tuple[int, ...]
    magnitude_mm: float = 0.0
    lose_count: bool = False


class SimInterferometer:
    """Three displacement channels (mm) at ``sample_rate_hz`` with a weather station."""

    def __init__(
        self,
        axis: SimAxis,
        environment: SimEnvironment | None = None,
        clock: Clock | None = None,
        seed: int = 0,
        sample_rate_hz: float = 10_000.0,
        abbe_vertical_mm: float = 25.0,
        abbe_horizontal_mm: float = 12.0,
        pitch_baseline_mm: float = 12.0,
        yaw_baseline_mm: float = 12.0,
        noise_nm: float = 3.0,
        beam_sign: int = 1,
        serial: str = "SIM-2000TR-0001",
        model: str = "SIOS SP 2000 TR (simulated)",
    ):
        self.axis = axis
        self.clock = clock or axis.clock
        self.environment = environment or axis.environment
        self.seed = int(seed)
        self.sample_rate_hz = float(sample_rate_hz)
        self.abbe_vertical_mm = float(abbe_vertical_mm)
        self.abbe_horizontal_mm = float(abbe_horizontal_mm)
        self.pitch_baseline_mm = float(pitch_baseline_mm)
        self.yaw_baseline_mm = float(yaw_baseline_mm)
        self.noise_nm = float(noise_nm)
        self.beam_sign = 1 if beam_sign >= 0 else -1
        self.identity = DeviceIdentity(role="interferometer", driver="sim", model=model, serial=serial, firmware="sim-1")
        # zero history: (time, offsets); a sample uses the last zero at or before its time, so
        # re-reading the past after a new zero gives the numbers it gave then
        self._zeros: list[tuple[float, np.ndarray]] = [(-math.inf, np.zeros(3))]
        self._zero_table: tuple = (None, None, None)  # _zero_at's arrays of self._zeros, rebuilt when it changes
        self._interruptions: list[_Window] = []
        self._spikes: list[_Window] = []
        self._k0 = self.index_at(math.floor(self.clock.now()))  # noise is counted from here

    # ------------------------------------------------------------------ grid
    def index_at(self, t: float) -> int:
        """First sample index whose time is ≥ t."""
        return int(math.ceil(round(t * self.sample_rate_hz, 6)))

    def time_of(self, k) -> np.ndarray:
        return np.asarray(k, dtype=np.float64) / self.sample_rate_hz

    # ------------------------------------------------------------------ physics
    def _raw(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c = self.axis.carriage(t)
        pitch = c.pitch_urad * 1e-6
        yaw = c.yaw_urad * 1e-6
        line = c.position_mm + self.abbe_vertical_mm * pitch + self.abbe_horizontal_mm * yaw
        return line + self.pitch_baseline_mm * pitch, line, line + self.yaw_baseline_mm * yaw

    def _zero_at(self, t: np.ndarray) -> np.ndarray:
        """Zero offsets (3 × len(t)) in force at each time."""
        if len(self._zeros) == 1:  # never zeroed: the same offsets everywhere (a broadcast view)
            return np.broadcast_to(self._zeros[0][1][:, None], (3, t.shape[0]))
        key = (len(self._zeros), self._zeros[-1][0])  # zero() appends (and trims) the history
        if self._zero_table[0] != key:
            self._zero_table = (key, np.array([z[0] for z in self._zeros]), np.stack([z[1] for z in self._zeros]))
        _, times, offs = self._zero_table  # offs: (n_zeros, 3)
        idx = np.searchsorted(times, t, side="right") - 1
        return offs[np.clip(idx, 0, len(self._zeros) - 1)].T

    def true_channels(self, t) -> np.ndarray:
        """Noise-free channel readings (mm) at ``t`` relative to the zero: for tests and diagnostics."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        raw = self._raw(t)
        z = self._zero_at(t)
        return np.stack([self.beam_sign * (raw[i] - z[i]) for i in range(3)])

    def zero(self) -> None:
        """Set all channels to zero at the current position (noise-free: the instrument averages)."""
        t = self.clock.now()
        raw = self._raw(np.array([t]))
        self._zeros.append((t, np.array([float(r[0]) for r in raw])))
        if len(self._zeros) > 1000:
            del self._zeros[1:500]

    @property
    def _zero(self) -> np.ndarray:
        return self._zeros[-1][1]

    def samples_k(self, k: np.ndarray) -> SampleBlock:
        k = np.asarray(k, dtype=np.int64)
        if k.size == 1 and k.ndim == 1 and not self._spikes and not self._interruptions:
            t1, c1, c2, c3 = self._sample1(int(k[0]))
            return SampleBlock(k=k, t=np.array([t1]), ch1=np.array([c1]), ch2=np.array([c2]), ch3=np.array([c3]),
                               status=np.full(1, SIGNAL_OK, dtype=np.int64))
        t = self.time_of(k)
        raw = np.stack(self._raw(t)) if k.size else np.empty((3, 0))
        # the three channels as rows of one array, their noise in one hash pass (the stream's
        # 10 kHz × 3 is the simulator's largest load): the same numbers as channel by channel
        chans = self.beam_sign * (raw - self._zero_at(t))
        chans += self.noise_nm * 1e-6 * noise.normals(self.seed, noise.STREAM_IFM, k - self._k0)
        chans = list(chans)
        status = np.full(k.shape, SIGNAL_OK, dtype=np.int64)
        for w in self._spikes:
            sel = (t >= w.t0) & (t < w.t1)
            if sel.any():
                for ch in w.channels:
                    chans[ch - 1] = np.where(sel, chans[ch - 1] + w.magnitude_mm, chans[ch - 1])
        for n, w in enumerate(self._interruptions):
            sel = (t >= w.t0) & (t < w.t1)
            if sel.any():
                status = np.where(sel, status | SIGNAL_BEAM_LOST, status)
                for ch in w.channels:
                    chans[ch - 1] = np.where(sel, np.nan, chans[ch - 1])
            if w.lose_count:
                # the fringe count is gone: readings come back with an unknown offset, flagged
                # invalid, until the next zero
                healed = min((zt for zt, _ in self._zeros if zt >= w.t1), default=math.inf)
                lost = (t >= w.t1) & (t < healed)
                if lost.any():
                    status = np.where(lost, status | SIGNAL_INVALID, status)
                    jump = 1e-3 * (1.0 + 50.0 * noise.uniform(self.seed, noise.STREAM_PHASE, np.array([n]))[0])
                    for ch in w.channels:
                        chans[ch - 1] = np.where(lost, chans[ch - 1] + jump, chans[ch - 1])
        return SampleBlock(k=k, t=t, ch1=chans[0], ch2=chans[1], ch3=chans[2], status=status)

    def _sample1(self, k: int) -> tuple[float, float, float, float]:
        """One sample (time, three channels) on floats: a capture's single reading (issue 16 goal 1:
        numpy on one-element arrays cost ~80 µs a reading). The same operations in the same order
        as the block path — :meth:`_raw`, :meth:`_zero_at`, ``noise.normals`` (``normal1`` is its
        value bit for bit) — so the same numbers (tests/daemon/test_sim_read1.py)."""
        t = float(np.float64(k) / self.sample_rate_hz)
        pos, pitch_urad, yaw_urad = self.axis.carriage1(t)
        pitch = pitch_urad * 1e-6
        yaw = yaw_urad * 1e-6
        line = pos + self.abbe_vertical_mm * pitch + self.abbe_horizontal_mm * yaw
        raw = (line + self.pitch_baseline_mm * pitch, line, line + self.yaw_baseline_mm * yaw)
        zero = self._zeros[bisect.bisect_right([z[0] for z in self._zeros], t) - 1][1]
        sigma = self.noise_nm * 1e-6
        n = k - self._k0
        return (t,) + tuple(float(self.beam_sign * (raw[i] - zero[i])) + sigma * noise.normal1(self.seed, noise.STREAM_IFM[i], n)
                            for i in range(3))

    def inputs_key(self) -> tuple:
        """Everything a sample depends on besides its index and the environment (a function of
        time): the axis's history and its scheduled events, the zeros, the fault windows.
        Equal keys, equal samples."""
        a = self.axis
        return (a._version, a._event_seq, len(a._events), len(self._zeros), id(self._zeros[-1]),
                tuple(map(id, self._interruptions)), tuple(map(id, self._spikes)))

    def fixed_before(self) -> float:
        """Samples before this time cannot change unless :meth:`inputs_key` does: the axis's
        next scheduled event (a limit switch, a drive fault, homing done) rewrites its history."""
        return min((e.t for e in self.axis._events), default=math.inf)

    def samples(self, t0: float, t1: float, step: int = 1) -> SampleBlock:
        """Every sample (or every ``step``-th grid index) with time in [t0, t1)."""
        k0 = self.index_at(t0)
        k1 = self.index_at(t1)
        if step > 1:
            k0 = -(-k0 // step) * step
        return self.samples_k(np.arange(k0, max(k0, k1), max(1, int(step)), dtype=np.int64))

    def environment_reading(self, t: float | None = None) -> EnvReading:
        return self.environment.reading(t)

    # ------------------------------------------------------------------ fault injection
    def interrupt_beam(self, duration_s: float, at: float | None = None, channels: tuple[int, ...] = (1, 2, 3), lose_count: bool = False) -> None:
        """Block the beam(s) from ``at`` (default now) for ``duration_s``: status BEAM_LOST, readings NaN.

        ``lose_count``: afterwards the readings carry an unknown offset and status INVALID
        until :meth:`zero` (what a homodyne counter does when the beam was really cut).
        """
        t0 = self.clock.now() if at is None else float(at)
        self._interruptions.append(_Window(t0, t0 + float(duration_s), tuple(channels), lose_count=lose_count))

    def inject_spike(self, magnitude_mm: float = 0.005, duration_s: float = 0.002, at: float | None = None, channels: tuple[int, ...] = (2,)) -> None:
        """A short disturbance the status word does not flag (vibration, air turbulence)."""
        t0 = self.clock.now() if at is None else float(at)
        self._spikes.append(_Window(t0, t0 + float(duration_s), tuple(channels), float(magnitude_mm)))

    def clear_faults(self) -> None:
        self._interruptions.clear()
        self._spikes.clear()

    def beam_ok(self, t: float | None = None) -> bool:
        t = self.clock.now() if t is None else t
        return not any(w.t0 <= t < w.t1 for w in self._interruptions)
