"""While the real-time sample stream flows, the axis poll shares the stream's wake-ups instead
of a timer of its own (issue 16: one timer for batch and state); without the stream it keeps
its own timer."""

from __future__ import annotations

import asyncio

import msgspec

from axiscal.bus.samples import SampleArrays
from axiscal.daemon import telemetry
from axiscal.daemon.clock import WallClock
from axiscal.daemon.drivers.base import AxisSnapshot, Fault, MotorStatus
from axiscal.schemas import SampleBatch


class _Pub:
    def __init__(self, log: list[str], what: str, sent: asyncio.Event) -> None:
        self.log, self.what, self.sent = log, what, sent

    def put(self, _msg) -> None:
        self.log.append(self.what)

    def put_payload(self, _data: bytes) -> None:
        self.log.append(self.what)
        self.sent.set()


class _Bus:
    def __init__(self) -> None:
        self.log: list[str] = []
        self.batch_sent = asyncio.Event()

    def publisher(self, key: str) -> _Pub:
        return _Pub(self.log, "batch" if key.endswith("samples") else "state", self.batch_sent)


class _Keys:
    def axis_state(self, name: str) -> str:
        return f"axiscal/test/axis/{name}/state"

    def ifm_samples(self) -> str:
        return "axiscal/test/ifm/samples"


class _Axis:
    def __init__(self) -> None:
        self.polls = 0
        self.polled = asyncio.Event()

    async def state(self) -> AxisSnapshot:
        self.polls += 1
        self.polled.set()
        return AxisSnapshot(1.0, 0.0, MotorStatus.ENABLED | MotorStatus.IN_POSITION, Fault(0), True)


class _Stream:
    """A real-time stream whose batches the test releases one by one."""

    def __init__(self) -> None:
        self.release: asyncio.Queue[None] = asyncio.Queue()
        self.seq = 0

    async def samples(self):
        while True:
            await self.release.get()
            self.seq += 1
            yield SampleArrays.of(self.seq, 100 * self.seq, [0.0], [0.0], [0.0], [0.0], [0])


async def _polls_after(axis: _Axis, n: int) -> None:
    while axis.polls < n:
        axis.polled.clear()
        await asyncio.wait_for(axis.polled.wait(), 10)


async def test_the_axis_poll_waits_for_the_stream_s_wake_up_while_it_flows(monkeypatch) -> None:
    monkeypatch.setattr(telemetry, "AXIS_PERIOD_S", 0.01)
    monkeypatch.setattr(telemetry, "AXIS_SLACK_S", 30.0, raising=False)  # the fallback timer is out of the picture
    bus, axis, stream = _Bus(), _Axis(), _Stream()
    t = telemetry.Telemetry(bus, _Keys(), WallClock(), {"X": axis}, stream)  # type: ignore[arg-type]
    loop = asyncio.get_running_loop()
    tasks = [loop.create_task(t._samples()), loop.create_task(t._axes())]
    try:
        await _polls_after(axis, 1)
        stream.release.put_nowait(None)  # the stream flows: every pause that starts after this batch is the stream's
        await asyncio.wait_for(bus.batch_sent.wait(), 10)
        await _polls_after(axis, axis.polls + 1)
        n = axis.polls
        await asyncio.sleep(0.3)  # 30 poll periods without a batch: a timer of its own would poll ~30 times
        assert axis.polls == n
        stream.release.put_nowait(None)
        await _polls_after(axis, n + 1)  # the batch's wake-up polls the axis, right after the batch
        assert bus.log[-2:] == ["batch", "state"]
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


async def test_without_the_stream_the_axis_keeps_its_own_timer(monkeypatch) -> None:
    monkeypatch.setattr(telemetry, "AXIS_PERIOD_S", 0.01)
    monkeypatch.setattr(telemetry, "AXIS_SLACK_S", 0.01, raising=False)
    bus, axis, stream = _Bus(), _Axis(), _Stream()
    t = telemetry.Telemetry(bus, _Keys(), WallClock(), {"X": axis}, stream)  # type: ignore[arg-type]
    loop = asyncio.get_running_loop()
    tasks = [loop.create_task(t._samples()), loop.create_task(t._axes())]
    try:
        stream.release.put_nowait(None)
        await _polls_after(axis, 2)
        await _polls_after(axis, axis.polls + 5)  # the stream stalled after one batch: the polls go on
        assert bus.log.count("batch") == 1
    finally:
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)


async def test_the_simulated_real_time_stream_runs_on_the_telemetry_s_own_timer() -> None:
    """A driver with ``stream_due`` (the simulated interferometer) is streamed by a chain of
    loop timers, not its async ``samples()`` (issue 16: one loop iteration per batch);
    the batches are contiguous."""
    from axiscal.daemon.clock import ScaledClock
    from axiscal.daemon.config import default_config
    from axiscal.daemon.drivers.factory import build_instruments

    clock = ScaledClock(1.0)
    cell = build_instruments(default_config(), clock)
    drv = cell.interferometer
    await drv.connect()

    def no_generator():
        raise AssertionError("the async samples() stream was used")

    drv.samples = no_generator  # type: ignore[method-assign]
    got: list = []
    five = asyncio.Event()

    class _Collect:
        def put_payload(self, data: bytes) -> None:
            got.append(msgspec.msgpack.decode(data, type=SampleBatch))
            if len(got) == 5:
                five.set()

    class _OneBus:
        def publisher(self, _key):
            return _Collect()

    t = telemetry.Telemetry(_OneBus(), _Keys(), clock, {}, drv)  # type: ignore[arg-type]
    task = asyncio.get_running_loop().create_task(t._samples())
    try:
        await asyncio.wait_for(five.wait(), 20)
    finally:
        task.cancel()
        await asyncio.gather(task, return_exceptions=True)
    for a, b in zip(got, got[1:]):
        assert b.first_index == a.first_index + len(a.t) and b.seq == a.seq + 1
