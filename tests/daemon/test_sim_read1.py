"""A capture's single reading of the simulated interferometer is computed on floats (issue 16 goal 1),
bit for bit the value the block path gives for the same grid index."""

from __future__ import annotations

import numpy as np

from axiscal.daemon.clock import LockstepClock
from axiscal.daemon.config import default_config
from axiscal.daemon.drivers.base import MotionParams
from axiscal.daemon.drivers.factory import build_instruments


async def test_one_sample_is_the_block_paths_sample_during_moves_settling_and_after_zeros(monkeypatch):
    cell = build_instruments(default_config(), LockstepClock(1e4, start=1_800_000_000.0))
    m, drv = cell.motion["X"], cell.interferometer
    ifm = drv.ifm
    await m.connect()
    await drv.connect()
    await m.enable()
    await m.home(300.0)
    await m.set_motion(MotionParams(50.0, 4800.0, 4800.0, 6000.0))
    block_calls = []
    real_sample1 = ifm._sample1
    monkeypatch.setattr(ifm, "_sample1", lambda k: block_calls.append(k) or real_sample1(k))
    checked = 0
    for target, zero in ((10.0, True), (9.0, False), (163.0, False), (44.0, True)):
        await m.move_absolute(target)
        for _ in range(25):  # through the profile, the settling and after it
            await cell.clock.sleep(0.0517)
            k = ifm.index_at(cell.clock.now())
            one = ifm.samples_k(np.array([k], dtype=np.int64))
            block = ifm.samples_k(np.array([k, k + 1], dtype=np.int64))
            for name in ("t", "ch1", "ch2", "ch3", "status"):
                assert getattr(one, name)[0] == getattr(block, name)[0], (name, k)
            checked += 1
        await m.wait_in_position(60.0)
        if zero:
            await drv.zero()
    assert checked == 100 and len(block_calls) == 100  # every single-index call took the float path
    batch = await drv.read(1)  # what a capture reads
    assert len(batch.ch2_mm) == 1 and batch.status == [0] and len(block_calls) == 101
    ifm.interrupt_beam(0.01)  # a fault window: the block path decides (NaN, status bits)
    k = ifm.index_at(cell.clock.now())
    assert np.isnan(ifm.samples_k(np.array([k + 1])).ch1[0])
    assert len(block_calls) == 101
