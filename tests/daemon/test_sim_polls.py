"""The simulated controller's in-position wait skips the polls whose answer is known (issue 16 goal 1).

On a lockstep clock at a high time scale a seed move used to be ~30 polls, each a loop
iteration that only yielded. The skipped polls' instants are computed with the same
arithmetic, so the clock lands on the very instant the poll-by-poll loop reaches: the
reference here is that loop (``_sleep_for`` for ``_quiet_sleep``), on a twin cell.
"""

from __future__ import annotations

import pytest

from axiscal.daemon.clock import LockstepClock
from axiscal.daemon.config import default_config
from axiscal.daemon.drivers.base import MotionFault, MotionParams
from axiscal.daemon.drivers.factory import build_instruments
from axiscal.daemon.drivers.sim import SimMotionController

TARGETS = [10.0, 9.0, 27.0, 10.0, 163.0, 164.0, 163.0, 44.0]


async def _cell(scale: float, poll_by_poll: bool, monkeypatch):
    cell = build_instruments(default_config(), LockstepClock(scale, start=1_800_000_000.0))
    m = cell.motion["X"]
    if poll_by_poll:
        monkeypatch.setattr(m, "_quiet_sleep", m._sleep_for)
    polls = []
    real_poll = m.axis.motion_poll
    monkeypatch.setattr(m.axis, "motion_poll", lambda: polls.append(m.clock.now()) or real_poll())
    await m.connect()
    await m.enable()
    await m.home(300.0)
    await m.set_motion(MotionParams(50.0, 4800.0, 4800.0, 6000.0))
    return cell, m, polls


@pytest.mark.parametrize("scale", [1e4, 1e3])
async def test_a_move_lands_on_the_poll_by_poll_instant_with_two_polls(scale, monkeypatch):
    fast_cell, fast, fast_polls = await _cell(scale, False, monkeypatch)
    ref_cell, ref, ref_polls = await _cell(scale, True, monkeypatch)
    for target in TARGETS:
        n_fast, n_ref = len(fast_polls), len(ref_polls)
        await fast.move_absolute(target)
        await ref.move_absolute(target)
        a = await fast.wait_in_position(60.0)
        b = await ref.wait_in_position(60.0)
        assert fast.clock.now() == ref.clock.now()  # bit for bit: the same instant in position
        assert a == b  # the same snapshot (position with its noise, status)
        assert fast_polls[-1] == ref_polls[-1]
        # the reference polls every 20 ms (simulated); skipped: the polls of one loop-honourable wait (1 ms real)
        assert len(fast_polls) - n_fast <= (3 if scale >= 1e4 else 8) < len(ref_polls) - n_ref


async def test_a_scheduled_drive_fault_is_seen_at_the_poll_the_poll_by_poll_loop_sees_it(monkeypatch):
    _, fast, fast_polls = await _cell(1e4, False, monkeypatch)
    _, ref, ref_polls = await _cell(1e4, True, monkeypatch)
    for m in (fast, ref):
        await m.move_absolute(150.0)
        m.inject_drive_fault(after_s=0.4371)  # mid-move
    errors = []
    for m in (fast, ref):
        with pytest.raises(MotionFault) as exc:
            await m.wait_in_position(60.0)
        errors.append((str(exc.value), m.clock.now()))
    assert errors[0] == errors[1]
    assert fast_polls[-1] == ref_polls[-1]


async def test_at_time_scale_one_every_poll_is_made(monkeypatch):
    """Nothing to skip where each poll is a real sleep (20 ms): the live views see the axis move."""
    m = SimMotionController.__new__(SimMotionController)
    m.clock = LockstepClock(1.0, start=1_800_000_000.0)

    class Axis:
        def next_change_s(self):
            return 5.0

        def quiet_until(self):
            return m.clock.now() + 5.0

        def change_times(self):
            return [m.clock.now() + 5.0]

    m.axis = Axis()
    m._drop_at = m._hang_at = float("inf")
    assert m._quiet_sleep(m.clock.now() + 60.0) == m._sleep_for(m.clock.now() + 60.0) == 0.02
