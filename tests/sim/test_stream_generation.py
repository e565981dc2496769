"""The stream's sample generation (issue 16): faster, and bit for bit the numbers it gave before.

The previous implementations (per-uniform hashing, channel by channel) are kept here as
the reference: a recorded simulation must not change when the code gets faster.
"""

from __future__ import annotations

import numpy as np
import pytest

from axiscal.daemon.config import default_config
from axiscal.daemon.drivers.factory import build_instruments
from axiscal.daemon.sim import noise
from axiscal.daemon.sim.clock import ManualClock
from axiscal.schemas import SampleBatch, encode


def _reference_uniform(seed: int, stream: int, k) -> np.ndarray:
    kk = np.asarray(k).astype(np.int64).astype(np.uint64)
    with np.errstate(over="ignore"):
        x = noise._mix(kk * noise._GOLD + noise._key(seed, stream))
    return ((x >> np.uint64(11)).astype(np.float64) + 0.5) * (1.0 / 9007199254740992.0)


def _reference_normal(seed: int, stream: int, k) -> np.ndarray:
    kk = np.asarray(k).astype(np.int64)
    u1 = _reference_uniform(seed, stream, kk)
    u2 = _reference_uniform(seed, stream ^ 0x5A5A5A5A, kk)
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


def _reference_samples_k(ifm, k: np.ndarray) -> list[np.ndarray]:
    """The channels as ``SimInterferometer.samples_k`` computed them before (no faults injected)."""
    t = ifm.time_of(k)
    raw = ifm._raw(t)
    times = np.array([z[0] for z in ifm._zeros])
    idx = np.clip(np.searchsorted(times, t, side="right") - 1, 0, len(ifm._zeros) - 1)
    z = np.stack([z[1] for z in ifm._zeros])[idx].T
    return [ifm.beam_sign * (raw[i] - z[i]) + ifm.noise_nm * 1e-6 * _reference_normal(ifm.seed, noise.STREAM_IFM[i], k - ifm._k0)
            for i in range(3)]


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.shape == b.shape and np.array_equal(np.asarray(a, np.float64).view(np.uint64), np.asarray(b, np.float64).view(np.uint64))


@pytest.mark.parametrize("n", [1, 7, 100, 1001])
def test_normals_are_the_per_stream_normals_bit_for_bit(n):
    rng = np.random.default_rng(n)
    k = rng.integers(-(2**40), 2**62, n)
    streams = noise.STREAM_IFM
    rows = noise.normals(12345, streams, k)
    assert rows.shape == (3, n)
    for row, s in zip(rows, streams):
        assert _same_bits(row, _reference_normal(12345, s, k))
        assert _same_bits(noise.normal(12345, s, k), row)


def test_normal_keeps_the_shape_of_its_counters():
    assert noise.normal(1, 2, np.array([5])).shape == (1,)
    assert noise.normal(1, 2, np.arange(6).reshape(2, 3)).shape == (2, 3)
    assert noise.normal1(1, 2, 5) == float(_reference_normal(1, 2, np.array([5]))[0])


def test_samples_are_the_previous_implementation_s_numbers_moving_and_after_zeros():
    clock = ManualClock()
    cell = build_instruments(default_config(), clock)
    ifm, axis = cell.interferometer.ifm, cell.sim_axes["X"]
    axis.enable()
    axis.move_to(80.0)
    clock.advance(0.05)
    k0 = ifm.index_at(clock.now())
    for n, zero in ((100, False), (2500, False), (100, True), (2500, True)):
        if zero:
            ifm.zero()
            clock.advance(0.2)
        k = k0 - 300 + np.arange(n, dtype=np.int64)  # across the zero and the move
        block = ifm.samples_k(k)
        for got, want in zip((block.ch1, block.ch2, block.ch3), _reference_samples_k(ifm, k)):
            assert _same_bits(got, want)


class _LateClock(ManualClock):
    """Every sleep ends 0.6 ms late, like an asyncio timer rounded up to the next millisecond."""

    async def sleep(self, seconds: float) -> None:
        self.advance(max(0.0, seconds) + 0.0006)


async def test_a_stream_batch_holds_every_sample_that_exists_when_it_is_sent():
    clock = _LateClock()
    cell = build_instruments(default_config(), clock)
    drv = cell.interferometer
    await drv.connect()
    batches = []
    async for b in drv.samples():
        assert clock.now() - b.t[-1] < 1.0 / drv.sample_rate_hz  # the newest sample, not one 0.6 ms old
        assert b.t[-1] <= clock.now()  # never one from the future
        batches.append(b)
        if len(batches) == 5:
            break
    assert all(len(b.t) >= drv.batch_size for b in batches) and any(len(b.t) > drv.batch_size for b in batches)
    for a, b in zip(batches, batches[1:]):  # contiguous: nothing lost, nothing twice
        assert b.first_index == a.first_index + len(a.t) and b.seq == a.seq + 1


async def test_the_stream_computes_ahead_yet_every_batch_is_what_it_would_be_when_due():
    """Commands, a zero and fault windows in the middle of the stream: each batch is still
    the on-demand computation of its samples, though most batches come from a block."""
    clock = ManualClock()
    cell = build_instruments(default_config(), clock)
    drv, motion = cell.interferometer, cell.motion["X"]
    ifm, axis = drv.ifm, cell.sim_axes["X"]
    await drv.connect()
    await motion.connect()
    await motion.enable()
    calls = []
    compute = ifm.samples_k
    ifm.samples_k = lambda k: calls.append(len(k)) or compute(k)  # count the driver's computations
    events = {5: lambda: axis.move_to(60.0), 12: ifm.zero, 17: lambda: ifm.interrupt_beam(0.003),
              23: lambda: ifm.inject_spike(0.002, 0.004, at=clock.now() + 0.005), 30: lambda: axis.move_to(20.0),
              36: ifm.clear_faults, 40: lambda: motion.inject_drive_fault(after_s=0.0042)}
    n = 0
    async for b in drv.samples():
        k = np.asarray(range(b.first_index, b.first_index + len(b.t)), dtype=np.int64)
        due = compute(k)  # what computing this batch now gives
        for got, want in zip((b.t, b.ch1_mm, b.ch2_mm, b.ch3_mm, b.status), due):
            assert _same_bits(np.asarray(got, dtype=np.float64), np.asarray(want, dtype=np.float64))
        # and what goes on the bus is the Struct of those samples, byte for byte (written from the block's bytes)
        assert b.payload() == encode(SampleBatch(seq=b.seq, first_index=b.first_index, t=due.t.tolist(), ch1_mm=due.ch1.tolist(),
                                                 ch2_mm=due.ch2.tolist(), ch3_mm=due.ch3.tolist(), status=due.status.tolist()))
        n += 1
        if n in events:
            events[n]()
        if n == 48:
            break
    assert len(calls) <= n // 3  # blocks of several batches, recomputed after each change



async def test_a_block_ends_before_the_axis_s_next_scheduled_event():
    """A drive fault scheduled inside a block's span: the samples after it show the stop, as
    they would when due (nothing else syncs the axis in between here)."""
    clock = ManualClock()
    cell = build_instruments(default_config(), clock)
    drv, motion, axis = cell.interferometer, cell.motion["X"], cell.sim_axes["X"]
    await drv.connect()
    await motion.connect()
    await motion.enable()
    axis.move_to(120.0)
    clock.advance(0.01)
    batches = []
    async for b in drv.samples():
        batches.append(b)
        if len(batches) == 2:
            motion.inject_drive_fault(after_s=0.025)  # due within the next block, after its first batch
        if len(batches) == 25:
            break
    for b in batches:  # the history is final now: recomputing gives what each sample was when due
        want = drv.ifm.samples_k(np.arange(b.first_index, b.first_index + len(b.t), dtype=np.int64))
        assert _same_bits(np.asarray(b.ch2_mm), want.ch2)


async def test_stream_due_sends_what_samples_would_contiguously_and_stops_at_a_closed_gate():
    """The telemetry's own-timer stream (issue 16): each call returns the batch that exists
    at its wake-up — contiguous, the newest sample never older than the wake-up, the samples
    as computed when due — and hands over to ``samples()`` when the device is dropped."""
    clock = _LateClock()
    cell = build_instruments(default_config(), clock)
    drv = cell.interferometer
    await drv.connect()
    batches = []
    while len(batches) < 6:
        b, wait = drv.stream_due()
        assert wait is not None and wait >= 0 or b is not None
        if b is None:
            await clock.sleep(wait)  # 0.6 ms late, like the loop's timer
            continue
        now = clock.now()
        assert b.t[-1] <= now and now - b.t[-1] < 1.0 / drv.sample_rate_hz
        want = drv.ifm.samples_k(np.arange(b.first_index, b.first_index + b.n, dtype=np.int64))
        assert b.payload() == encode(SampleBatch(seq=b.seq, first_index=b.first_index, t=want.t.tolist(), ch1_mm=want.ch1.tolist(),
                                                 ch2_mm=want.ch2.tolist(), ch3_mm=want.ch3.tolist(), status=want.status.tolist()))
        batches.append(b)
        await clock.sleep(wait)
    for a, b in zip(batches, batches[1:]):
        assert b.first_index == a.first_index + a.n and b.seq == a.seq + 1
    assert any(b.n > drv.batch_size for b in batches)  # the late wake-ups' extra samples went along
    drv.drop_connection()
    assert drv.stream_due() == (None, None)
