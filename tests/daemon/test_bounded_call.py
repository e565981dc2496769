"""A driver call bounded in real time runs in the caller's task (issue 16 goal 1: no task per call)."""

from __future__ import annotations

import asyncio

import pytest

from axiscal.daemon.clock import LockstepClock
from axiscal.daemon.drivers.base import DeviceTimeout
from axiscal.daemon.sequencer.runner import bounded_call


async def test_the_call_runs_in_the_callers_task_and_a_hang_is_a_device_timeout():
    clock = LockstepClock(1e4)
    caller = asyncio.current_task()

    async def which_task():
        return asyncio.current_task()

    assert await bounded_call(which_task(), clock, 1.0) is caller  # wait_for ran it in a task of its own
    hung = asyncio.Event()
    with pytest.raises(DeviceTimeout, match="did not answer within 0.05 s"):
        await bounded_call(hung.wait(), clock, 0.05)


async def test_a_cancel_of_the_caller_stays_a_cancel():
    clock = LockstepClock(1e4)
    started = asyncio.Event()

    async def slow():
        started.set()
        await asyncio.sleep(10)

    task = asyncio.ensure_future(bounded_call(slow(), clock, 5.0))
    await started.wait()
    task.cancel()
    with pytest.raises(asyncio.CancelledError):
        await task
