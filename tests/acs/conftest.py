"""ACS fixtures: an emulator on a free loopback port and the real driver connected to it."""

from __future__ import annotations

import pytest

from axiscal.daemon.clock import ScaledClock
from axiscal.daemon.drivers.acs import AcsMotionController
from axiscal.daemon.sim.acs_emulator import AcsEmulator
from axiscal.daemon.sim.axis import AxisModel

TIME_SCALE = 50.0


@pytest.fixture
def clock() -> ScaledClock:
    return ScaledClock(TIME_SCALE)


@pytest.fixture
async def emulator(clock: ScaledClock):
    # power-on 37 mm away from the home index, so homing is a real move
    emu = AcsEmulator(port=0, axes=2, clock=clock, seed=3, model=AxisModel(start_mm=37.0))
    await emu.start()
    yield emu
    await emu.stop()


@pytest.fixture
async def driver(emulator: AcsEmulator, clock: ScaledClock):
    drv = AcsMotionController("127.0.0.1", emulator.port, axis=0, timeout_s=1.0, clock=clock)
    await drv.connect()
    yield drv
    await drv.close()
