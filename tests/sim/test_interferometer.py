"""The simulated triple-beam interferometer: a fixed sample grid, determinism, angles, faults."""

from __future__ import annotations

import numpy as np
import pytest

from axiscal.daemon.sim.axis import AxisModel, SimAxis
from axiscal.daemon.sim.clock import ManualClock
from axiscal.daemon.sim.environment import SimEnvironment
from axiscal.daemon.sim.interferometer import SimInterferometer
from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST, SIGNAL_INVALID, SIGNAL_OK


def cell(seed: int = 0, model: AxisModel | None = None, **kw):
    clk = ManualClock()
    env = SimEnvironment(clk, seed)
    ax = SimAxis(model, clk, seed=seed, environment=env)
    ifm = SimInterferometer(ax, env, clk, seed=seed, **kw)
    ax.enable()
    clk.advance(0.1)
    return clk, ax, ifm


def scripted(seed: int):
    clk, ax, ifm = cell(seed)
    t0 = clk.now()
    ifm.zero()
    for target in (20.0, 60.0, 35.0):
        ax.move_to(target)
        clk.advance(2.5)
    return t0, clk, ifm


def test_same_seed_gives_identical_samples_however_they_are_fetched():
    t0, clk, a = scripted(3)
    _, _, b = scripted(3)
    whole = a.samples(t0, t0 + 7.0)
    assert len(whole) == 70_000  # 10 kHz grid, [t0, t1)
    pieces = [b.samples(t0 + k * 0.7, t0 + (k + 1) * 0.7) for k in range(10)]
    for name in ("k", "t", "ch1", "ch2", "ch3", "status"):
        joined = np.concatenate([getattr(p, name) for p in pieces])
        assert np.array_equal(getattr(whole, name), joined), name
    again = a.samples(t0 + 3.0, t0 + 3.1)  # re-reading the past gives the same numbers
    sel = (whole.t >= t0 + 3.0) & (whole.t < t0 + 3.1)
    assert np.array_equal(again.ch2, whole.ch2[sel])
    _, _, c = scripted(4)
    assert not np.array_equal(c.samples(t0, t0 + 7.0).ch2, whole.ch2)


def test_samples_unpack_and_follow_the_axis():
    clk, ax, ifm = cell()
    ifm.zero()
    ax.move_to(40.0)
    clk.advance(3.0)
    t, ch1, ch2, ch3, status = ifm.samples(clk.now() - 0.01, clk.now())
    assert np.all(status == SIGNAL_OK)
    assert np.all(np.diff(t) > 0)
    # 40 mm travel seen within the axis' errors (tens of µm at most), noise a few nm
    assert np.mean(ch2) == pytest.approx(40.0, abs=0.03)
    assert np.std(ch2) < 20e-6


def test_outer_beams_see_pitch_and_yaw_over_their_baselines():
    clk, ax, ifm = cell(pitch_baseline_mm=15.0, yaw_baseline_mm=10.0, noise_nm=0.0)
    ifm.zero()
    at_zero = ax.carriage(clk.now())  # the zero removes the angles there from every channel
    for target in (30.0, 90.0, 150.0):
        ax.move_to(target)
        clk.advance(5.0)
        t = clk.now()
        ch = ifm.true_channels(t)
        c = ax.carriage(t)
        pitch_urad = (ch[0] - ch[1]) / 15.0 * 1e6
        yaw_urad = (ch[2] - ch[1]) / 10.0 * 1e6
        assert pitch_urad[0] == pytest.approx(c.pitch_urad[0] - at_zero.pitch_urad[0], abs=0.01)
        assert yaw_urad[0] == pytest.approx(c.yaw_urad[0] - at_zero.yaw_urad[0], abs=0.01)
        assert abs(pitch_urad[0]) > 0.5  # the angles really vary along the travel


def test_abbe_offset_turns_pitch_into_a_position_error():
    model = AxisModel(repeatability_um=0.0)
    clk, ax, near = cell(model=model, abbe_vertical_mm=0.0, abbe_horizontal_mm=0.0, noise_nm=0.0)
    far = SimInterferometer(ax, near.environment, clk, abbe_vertical_mm=100.0, abbe_horizontal_mm=0.0, noise_nm=0.0)
    near.zero()
    far.zero()
    ax.move_to(60.0)
    clk.advance(4.0)
    t = clk.now()
    d_um = (far.true_channels(t)[1][0] - near.true_channels(t)[1][0]) * 1000.0
    pitch_change = model.pitch_urad(60.0) - model.pitch_urad(0.0)
    assert d_um == pytest.approx(100.0 * float(pitch_change) * 1e-3, abs=0.01)


def test_beam_interruption_flags_status_and_invalidates_readings():
    clk, ax, ifm = cell()
    ifm.zero()
    t0 = clk.now()
    ifm.interrupt_beam(0.5, at=t0 + 1.0)
    clk.advance(2.0)
    b = ifm.samples(t0, t0 + 2.0)
    bad = (b.t >= t0 + 1.0) & (b.t < t0 + 1.5)
    assert bad.sum() == 5000
    assert np.all(b.status[bad] & SIGNAL_BEAM_LOST)
    assert np.all(np.isnan(b.ch2[bad])) and np.all(np.isnan(b.ch1[bad]))
    assert np.all(b.status[~bad] == SIGNAL_OK)
    assert np.all(np.isfinite(b.ch2[~bad]))
    assert not ifm.beam_ok(t0 + 1.2) and ifm.beam_ok(t0 + 1.6)


def test_spike_disturbs_readings_without_flagging_them():
    clk, ax, ifm = cell()
    ifm.zero()
    t0 = clk.now()
    ifm.inject_spike(0.01, duration_s=0.002, at=t0 + 0.5)
    clk.advance(1.0)
    b = ifm.samples(t0, t0 + 1.0)
    hit = (b.t >= t0 + 0.5) & (b.t < t0 + 0.502)
    assert np.all(b.status == SIGNAL_OK)
    assert np.min(b.ch2[hit]) - np.median(b.ch2) > 0.009
    assert np.max(np.abs(b.ch2[~hit] - np.median(b.ch2))) < 1e-4


def test_environment_drifts_slowly_around_the_workshop_values():
    clk = ManualClock()
    env = SimEnvironment(clk, seed=1)
    readings = []
    for _ in range(120):
        readings.append(env.reading())
        clk.advance(30.0)  # one hour
    air = np.array([r.air_temp_c[0] for r in readings])
    p = np.array([r.pressure_pa for r in readings])
    wl = np.array([r.wavelength_nm for r in readings])
    assert np.all(np.abs(air - 21.14) < 0.06)
    assert np.ptp(air) > 0.005  # it drifts
    assert np.max(np.abs(np.diff(air))) < 0.01  # but slowly (30 s steps)
    assert np.all(np.abs(p - 98608) < 15)
    assert np.all((632.80 < wl) & (wl < 632.84))
    again = SimEnvironment(ManualClock(), seed=1).reading(readings[10].time)
    assert again == readings[10]


def test_a_cut_beam_that_loses_the_count_stays_invalid_until_zeroed():
    clk, ax, ifm = cell()
    ifm.zero()
    t0 = clk.now()
    ifm.interrupt_beam(0.2, at=t0 + 0.5, lose_count=True)
    clk.advance(1.0)
    before_rezero = ifm.samples(t0, t0 + 1.0)
    after_cut = before_rezero.t >= t0 + 0.7
    assert np.all(before_rezero.status[after_cut] & SIGNAL_INVALID)
    assert abs(np.mean(before_rezero.ch2[after_cut])) > 5e-4  # the count jumped
    ifm.zero()
    clk.advance(1.0)
    fresh = ifm.samples(t0 + 1.0 + 1e-3, t0 + 2.0)
    assert np.all(fresh.status == SIGNAL_OK)
    assert abs(np.mean(fresh.ch2)) < 1e-4
    # the past reads as it did, despite the new zero
    again = ifm.samples(t0, t0 + 1.0)
    assert np.array_equal(again.status, before_rezero.status)
    assert np.array_equal(again.ch2, before_rezero.ch2, equal_nan=True)
