"""The simulated axis behaves like the controller: status bits, limits, faults, homing, error map, errors."""

from __future__ import annotations

import numpy as np
import pytest

from axiscal.daemon.drivers.base import Fault, MotorStatus
from axiscal.daemon.sim.axis import AxisModel, SimAxis
from axiscal.daemon.sim.clock import ManualClock
from axiscal.daemon.sim.errors import E_DISABLED, E_FAULTED, E_HARD_RIGHT, E_RANGE, E_SOFT_LEFT, E_SOFT_RIGHT, SimCommandError


def make(model: AxisModel | None = None, seed: int = 0) -> tuple[SimAxis, ManualClock]:
    clk = ManualClock()
    ax = SimAxis(model, clk, seed=seed)
    ax.enable()
    clk.advance(0.1)
    return ax, clk


def run_until_in_position(ax: SimAxis, clk: ManualClock, dt: float = 0.001, limit_s: float = 30.0) -> float:
    t0 = clk.now()
    while MotorStatus.IN_POSITION not in ax.status():
        clk.advance(dt)
        assert clk.now() - t0 < limit_s, "never in position"
    return clk.now() - t0


def test_status_bits_through_a_move_and_the_settling():
    ax, clk = make()
    ax.set_acceleration(20000.0)
    ax.set_jerk(1.0e6)  # a hard stop rings visibly
    assert ax.status() == MotorStatus.ENABLED | MotorStatus.IN_POSITION
    ax.move_to(50.0)
    seen_accel = False
    moving_off_at = None
    outside_window_after_profile = False
    while True:
        st = ax.status()
        fpos = ax.feedback_mm()
        if MotorStatus.ACCELERATING in st:
            seen_accel = True
            assert MotorStatus.MOVING in st
        if MotorStatus.MOVING in st:
            assert MotorStatus.IN_POSITION not in st
        elif moving_off_at is None:
            moving_off_at = clk.now()
        if moving_off_at is not None and MotorStatus.IN_POSITION not in st and abs(fpos - 50.0) >= ax.in_position_window:
            outside_window_after_profile = True
        if MotorStatus.IN_POSITION in st:
            assert abs(fpos - 50.0) < ax.in_position_window
            break
        clk.advance(0.0005)
        assert clk.now() < 1_750_000_100
    assert seen_accel
    assert outside_window_after_profile, "the settling oscillation should leave the window after the profile ends"
    assert clk.now() > moving_off_at
    assert ax.reference_mm() == pytest.approx(50.0, abs=1e-9)


def test_following_error_lags_in_the_direction_of_motion_and_scales_with_speed():
    ax, clk = make()
    lags = {}
    for v in (2.0, 50.0):
        ax.set_velocity(v)
        start = ax.reference_mm()
        ax.move_to(start + 60.0)
        clk.advance(0.5 + 30.0 / v)  # mid-move: cruising
        assert abs(ax.velocity_mm_s() - v) < 0.01 * v
        lags[v] = ax.reference_mm() - ax.feedback_mm()
        run_until_in_position(ax, clk, dt=0.05)
    assert lags[2.0] > 0 and lags[50.0] > 0  # behind the command while moving up
    assert lags[2.0] < 0.0002  # the seed's commissioning figure: below 0.2 µm at 2 mm/s
    assert lags[50.0] / lags[2.0] == pytest.approx(25.0, rel=0.15)


def test_soft_limit_refusal_sets_the_fault_bit_and_does_not_move():
    ax, clk = make()
    left, right = ax.soft_limits
    with pytest.raises(SimCommandError) as e:
        ax.move_to(right + 1.0)
    assert e.value.code == E_SOFT_RIGHT
    assert Fault.SOFT_RIGHT_LIMIT in ax.faults()
    assert MotorStatus.MOVING not in ax.status()
    with pytest.raises(SimCommandError) as e:
        ax.move_to(left - 1.0)
    assert e.value.code == E_SOFT_LEFT
    assert Fault.SOFT_LEFT_LIMIT in ax.faults()
    ax.clear_faults()
    assert ax.faults() == Fault(0)
    ax.move_to(right - 1.0)  # inside: accepted
    assert MotorStatus.MOVING in ax.status()


def test_commands_are_refused_while_disabled_and_values_out_of_range():
    clk = ManualClock()
    ax = SimAxis(None, clk)
    with pytest.raises(SimCommandError) as e:
        ax.move_to(10.0)
    assert e.value.code == E_DISABLED
    with pytest.raises(SimCommandError) as e:
        ax.set_velocity(1.0e6)
    assert e.value.code == E_RANGE
    assert ax.velocity == AxisModel().velocity_mm_s


def test_crossing_a_hard_limit_kills_the_motor_with_the_limit_bit():
    ax, clk = make()
    ax.set_soft_limits(-10.0, 300.0)  # a mis-set soft limit lets the move reach the switch
    ax.move_to(250.0)
    clk.advance(10.0)
    f = ax.faults()
    assert Fault.RIGHT_LIMIT in f
    assert MotorStatus.ENABLED not in ax.status()
    hard_right = ax.hard_limits[1]
    assert ax.feedback_mm() == pytest.approx(hard_right, abs=0.01)
    ax.clear_faults()
    assert Fault.RIGHT_LIMIT in ax.faults(), "the switch is still pressed"
    ax.enable()
    with pytest.raises(SimCommandError) as e:
        ax.move_to(hard_right + 1.0)
    assert e.value.code == E_HARD_RIGHT
    ax.move_to(100.0)  # away from the switch is allowed
    run_until_in_position(ax, clk, dt=0.01)
    assert ax.feedback_mm() == pytest.approx(100.0, abs=ax.in_position_window)


def test_homing_moves_to_the_index_and_sets_the_origin():
    clk = ManualClock()
    ax = SimAxis(AxisModel(start_mm=37.2), clk)
    ax.enable()
    assert not ax.homed
    assert ax.feedback_mm() == pytest.approx(0.0, abs=1e-4)  # incremental encoder: 0 at power-on
    ax.home()
    assert ax.homing and MotorStatus.IN_POSITION not in ax.status()
    clk.advance(0.5)
    assert not ax.homed
    for _ in range(100):
        clk.advance(0.1)
        if ax.homed:
            break
    assert ax.homed and not ax.homing
    assert float(ax.machine_position()[0]) == pytest.approx(0.0, abs=1e-3)  # physically at the index
    assert ax.feedback_mm() == pytest.approx(0.0, abs=1e-3)
    run_until_in_position(ax, clk)


def test_drive_fault_mid_move_stops_and_disables_until_cleared():
    ax, clk = make()
    ax.move_to(150.0)
    ax.inject_drive_fault(after_s=1.0)
    clk.advance(0.999)
    assert MotorStatus.MOVING in ax.status()
    clk.advance(0.01)
    assert Fault.DRIVE_ALARM in ax.faults()
    assert MotorStatus.ENABLED not in ax.status()
    here = ax.feedback_mm()
    assert 1.0 < here < 149.0
    clk.advance(5.0)
    assert ax.feedback_mm() == pytest.approx(here, abs=1e-5)  # stopped where the fault hit
    with pytest.raises(SimCommandError) as e:
        ax.enable()
    assert e.value.code == E_FAULTED
    ax.clear_faults()
    ax.enable()
    ax.move_to(10.0)
    run_until_in_position(ax, clk, dt=0.01)


def test_halt_decelerates_and_stays_enabled_kill_disables():
    ax, clk = make()
    ax.move_to(180.0)
    clk.advance(1.0)
    ax.halt()
    run_until_in_position(ax, clk)
    stopped = ax.feedback_mm()
    assert 10.0 < stopped < 179.0
    assert ax.reference_mm() == pytest.approx(stopped, abs=ax.in_position_window)
    ax.move_to(10.0)
    clk.advance(0.5)
    ax.kill()
    assert MotorStatus.ENABLED not in ax.status()


def test_move_by_is_relative_to_the_commanded_position():
    ax, clk = make()
    ax.move_to(20.0)
    run_until_in_position(ax, clk)
    ax.move_by(-5.5)
    run_until_in_position(ax, clk)
    assert ax.reference_mm() == pytest.approx(14.5, abs=1e-9)


def _carriage_after(ax: SimAxis, clk: ManualClock, target: float, via: float | None = None) -> float:
    if via is not None:
        ax.move_to(via)
        run_until_in_position(ax, clk, dt=0.01)
    ax.move_to(target)
    run_until_in_position(ax, clk, dt=0.01)
    clk.advance(0.5)
    return float(ax.carriage().position_mm[0])


def test_reversal_is_the_lost_motion_and_repeats_with_the_configured_scatter():
    model = AxisModel(drift_um_per_hour=0.0)
    ax, clk = make(model)
    x = 100.0
    ups = [_carriage_after(ax, clk, x, via=x - 5) for _ in range(30)]
    downs = [_carriage_after(ax, clk, x, via=x + 5) for _ in range(30)]
    b_um = (np.mean(ups) - np.mean(downs)) * 1000.0
    expected = -float(model.backlash_mm(x)) * 1000.0
    assert b_um == pytest.approx(expected, abs=0.6)
    s_um = np.std(ups, ddof=1) * 1000.0
    assert 0.5 * model.repeatability_um < s_um < 1.5 * model.repeatability_um


def test_uploaded_error_map_moves_the_carriage_but_not_the_reading():
    ax, clk = make(AxisModel(repeatability_um=0.0, drift_um_per_hour=0.0))
    base = _carriage_after(ax, clk, 100.0, via=95.0)
    ax.set_error_map(0.0, 50.0, [0.0, 0.004, 0.008, 0.012, 0.016])  # +8 µm at 100 mm
    ax.set_error_map_enabled(True)
    run_until_in_position(ax, clk)
    shifted = _carriage_after(ax, clk, 100.0, via=95.0)
    assert (shifted - base) * 1000.0 == pytest.approx(8.0, abs=0.05)
    assert ax.feedback_mm() == pytest.approx(100.0, abs=ax.in_position_window)
    ax.set_error_map_enabled(False)
    back = _carriage_after(ax, clk, 100.0, via=95.0)
    assert (back - base) * 1000.0 == pytest.approx(0.0, abs=0.05)


def test_same_seed_same_commands_give_the_same_carriage_and_other_seeds_differ():
    def trace(seed: int) -> np.ndarray:
        clk = ManualClock()
        ax = SimAxis(None, clk, seed=seed)
        ax.enable()
        t0 = clk.now()
        for target in (30.0, 80.0, 55.0):
            ax.move_to(target)
            clk.advance(3.0)
        return ax.carriage(t0 + np.linspace(0.0, 9.0, 5000)).position_mm

    a, b, c = trace(7), trace(7), trace(8)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
