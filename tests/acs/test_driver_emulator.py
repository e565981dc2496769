"""The ACS driver against the loopback emulator, over real TCP on 127.0.0.1."""

from __future__ import annotations

import asyncio
import time

import numpy as np
import pytest

from axiscal.daemon.drivers.acs import AcsError, AcsMotionController, ControllerNotAnswering
from axiscal.daemon.drivers.base import (
    ConnectionLost,
    DeviceTimeout,
    ErrorMap,
    Fault,
    MotionController,
    MotionFault,
    MotionParams,
)


async def test_driver_is_a_motion_controller(driver: AcsMotionController) -> None:
    assert isinstance(driver, MotionController)
    ident = await driver.identity()
    assert ident.role == "motion" and ident.driver == "acs"
    assert "SPiiPlus" in ident.firmware
    assert str(driver.port) in ident.address


async def test_home_enable_and_run_a_small_program(driver: AcsMotionController, emulator) -> None:
    sim = emulator.axes[0]
    await driver.enable()
    snap = await driver.state()
    assert snap.enabled and not snap.homed

    await driver.move_absolute(20.0)
    await driver.wait_in_position(timeout_s=30)
    await driver.home(timeout_s=60)
    snap = await driver.state()
    assert snap.homed and not snap.moving
    assert abs(snap.position_mm) < sim.in_position_window  # user 0 is the home index now
    assert abs(float(sim.machine_position()[0]) - sim.model.home_mm) < 0.01  # and the carriage went there

    window = sim.in_position_window
    targets = [5.0, 12.5, 30.0, 12.5, 0.0]
    for target in targets:
        await driver.move_absolute(target)
        snap = await driver.wait_in_position(timeout_s=30)
        assert snap.in_position and not snap.moving
        assert abs(snap.position_mm - target) < window
        assert snap.reference_mm == pytest.approx(target, abs=1e-9)
        assert abs(sim.feedback_mm() - target) < window  # driver and simulator agree


async def test_motion_parameters_reach_the_axis(driver: AcsMotionController, emulator) -> None:
    params = MotionParams(velocity_mm_s=12.0, acceleration_mm_s2=150.0, deceleration_mm_s2=120.0, jerk_mm_s3=4000.0)
    await driver.set_motion(params)
    assert await driver.motion() == params
    sim = emulator.axes[0]
    assert (sim.velocity, sim.acceleration, sim.deceleration, sim.jerk) == (12.0, 150.0, 120.0, 4000.0)


async def test_move_beyond_soft_limit_raises_naming_it(driver: AcsMotionController) -> None:
    await driver.enable()
    await driver.set_soft_limits(-1.0, 50.0)
    assert await driver.soft_limits() == (-1.0, 50.0)
    with pytest.raises(MotionFault) as info:
        await driver.move_absolute(60.0)
    assert Fault.SOFT_RIGHT_LIMIT in info.value.faults
    assert "soft_right_limit" in str(info.value)
    assert "right software limit" in str(info.value)  # the controller's own text, fetched with ??<n>
    assert isinstance(info.value.__cause__, AcsError)
    # within the limits it still moves, and the fault clears
    await driver.clear_faults()
    await driver.move_absolute(10.0)
    snap = await driver.wait_in_position(timeout_s=30)
    assert not snap.faults


async def test_refused_command_carries_code_and_text(driver: AcsMotionController) -> None:
    with pytest.raises(AcsError) as info:
        await driver.command("FROBNICATE 0")
    assert info.value.code == 1002
    assert info.value.text == "Unrecognized command"
    # the link is still in step: the next query gets its own answer
    assert "SPiiPlus" in await driver.query("?VR")


async def test_move_on_disabled_axis_is_refused(driver: AcsMotionController) -> None:
    await driver.disable()
    with pytest.raises(MotionFault, match="disabled"):
        await driver.move_absolute(5.0)


async def test_drive_fault_mid_move_raises(driver: AcsMotionController, emulator) -> None:
    await driver.enable()
    await driver.move_absolute(150.0)
    emulator.inject_drive_fault(0, after_s=0.5)
    with pytest.raises(MotionFault) as info:
        await driver.wait_in_position(timeout_s=60)
    assert Fault.DRIVE_ALARM in info.value.faults
    assert "drive_alarm" in str(info.value)
    snap = await driver.state()
    assert not snap.enabled and 0.0 < snap.position_mm < 150.0  # stopped part-way


async def test_wait_in_position_times_out_on_its_clock(driver: AcsMotionController) -> None:
    await driver.enable()
    await driver.set_motion(MotionParams(1.0, 100.0, 100.0, 10000.0))
    await driver.move_absolute(100.0)  # 100 s of simulated motion
    with pytest.raises(DeviceTimeout, match="not in position within 2"):
        await driver.wait_in_position(timeout_s=2.0)
    await driver.halt()


async def test_dropped_connection_gives_connection_lost(driver: AcsMotionController, emulator) -> None:
    await driver.enable()
    await driver.set_motion(MotionParams(1.0, 100.0, 100.0, 10000.0))
    await driver.move_absolute(100.0)  # 100 s of simulated motion
    waiter = asyncio.create_task(driver.wait_in_position(timeout_s=600))
    await asyncio.sleep(0.05)
    emulator.drop_connections()
    t0 = time.monotonic()
    with pytest.raises(ConnectionLost) as info:
        await waiter
    assert time.monotonic() - t0 < driver.timeout_s + 1.0
    assert f"127.0.0.1:{emulator.port}" in str(info.value)
    with pytest.raises(ConnectionLost, match="connect"):
        await driver.state()
    await driver.connect()  # the controller is still there: a new link works
    assert (await driver.state()).moving


async def test_controller_that_stops_answering(driver: AcsMotionController, emulator) -> None:
    await driver.enable()
    emulator.hang()
    t0 = time.monotonic()
    with pytest.raises(ControllerNotAnswering) as info:
        await driver.move_absolute(10.0)
    elapsed = time.monotonic() - t0
    assert driver.timeout_s <= elapsed < driver.timeout_s + 1.0
    assert isinstance(info.value, DeviceTimeout) and isinstance(info.value, ConnectionLost)
    assert "did not answer 'PTP 0, 10'" in str(info.value)
    with pytest.raises(ConnectionLost):
        await driver.state()
    emulator.hang(False)
    await driver.connect()
    assert (await driver.state()).enabled


async def test_connect_to_nothing_is_a_clear_error(port: int) -> None:
    drv = AcsMotionController("127.0.0.1", port, timeout_s=0.5)
    with pytest.raises(ConnectionLost, match=f"cannot reach the ACS controller at 127.0.0.1:{port}"):
        await drv.connect()


async def test_error_map_upload_changes_the_emulated_axis(driver: AcsMotionController, emulator) -> None:
    sim = emulator.axes[0]
    await driver.enable()
    # non-equidistant table: the driver must resample it onto equal steps
    positions = [0.0, 10.0, 25.0, 50.0]
    corrections = [0.0, 0.020, 0.010, -0.030]
    await driver.upload_error_map(ErrorMap(positions, corrections))

    grid, values = sim.error_map
    steps = np.diff(grid)
    assert np.allclose(steps, steps[0]) and steps[0] <= 10.0
    assert grid[0] == 0.0 and grid[-1] == pytest.approx(50.0)
    assert np.allclose(values, np.interp(grid, positions, corrections), atol=1e-9)
    assert sim.error_map_enabled
    assert emulator.error_maps[0][0] == driver.map_zone

    await driver.move_absolute(10.0)
    snap = await driver.wait_in_position(timeout_s=30)
    assert abs(snap.position_mm - 10.0) < sim.in_position_window  # the controller reports the target
    machine_on = float(sim.machine_position()[0]) - sim.model.start_mm
    assert machine_on == pytest.approx(10.020, abs=0.002)  # but the motor went to target + correction

    await driver.set_error_map(False)
    assert not sim.error_map_enabled
    await driver.move_absolute(10.0)
    await driver.wait_in_position(timeout_s=30)
    machine_off = float(sim.machine_position()[0]) - sim.model.start_mm
    assert machine_off == pytest.approx(10.0, abs=0.002)


async def test_error_map_program_error_surfaces(driver: AcsMotionController) -> None:
    # corrections above 1 mm are refused by the controller while the buffer runs
    with pytest.raises(AcsError) as info:
        await driver.upload_error_map(ErrorMap([0.0, 10.0], [0.0, 5.0]))
    assert "error map" in info.value.text.lower()


async def test_homing_through_a_buffer(emulator, clock) -> None:
    drv = AcsMotionController("127.0.0.1", emulator.port, axis=1, timeout_s=1.0, clock=clock,
                              home_buffer=8, home_label="HOME1")
    async with drv:
        await drv.enable()
        await drv.home(timeout_s=60)
        snap = await drv.state()
        assert snap.homed and abs(snap.position_mm) < emulator.axes[1].in_position_window
        assert not emulator.axes[0].homed  # only axis 1 was homed


async def test_two_drivers_at_once(emulator, clock) -> None:
    a = AcsMotionController("127.0.0.1", emulator.port, axis=0, timeout_s=1.0, clock=clock)
    b = AcsMotionController("127.0.0.1", emulator.port, axis=1, timeout_s=1.0, clock=clock)
    async with a, b:
        await asyncio.gather(a.enable(), b.enable())
        await asyncio.gather(a.move_absolute(15.0), b.move_absolute(7.5))
        sa, sb = await asyncio.gather(a.wait_in_position(30), b.wait_in_position(30))
    window = emulator.axes[0].in_position_window
    assert abs(sa.position_mm - 15.0) < window
    assert abs(sb.position_mm - 7.5) < window


async def test_concurrent_calls_on_one_driver_stay_in_step(driver: AcsMotionController) -> None:
    """The lock keeps one command outstanding: parallel queries each get their own answer."""
    await driver.enable()
    await driver.move_absolute(3.0)
    await driver.wait_in_position(30)
    results = await asyncio.gather(*[driver.query("?VR") if i % 2 else driver.query("?RPOS(0)") for i in range(40)])
    for i, value in enumerate(results):
        if i % 2:
            assert "SPiiPlus" in value
        else:
            assert float(value) == pytest.approx(3.0, abs=1e-9)
