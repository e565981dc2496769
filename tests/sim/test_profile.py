"""Jerk-limited profiles: limits hold (checked by finite differences, not by the pieces) and moves arrive."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from axiscal.daemon.sim.profile import point_to_point, stop


def _kinematics(pieces, n=20001):
    t = np.linspace(0.0, pieces.duration, n)
    p, _, _ = pieces.evaluate(t)
    dt = t[1] - t[0]
    v = np.gradient(p, dt)
    a = np.gradient(v, dt)
    return t, p, v, a


@pytest.mark.parametrize(
    "p0,p1,v,a,d,j",
    [
        (10.0, 163.0, 50.0, 4800.0, 4800.0, 6000.0),  # the program defaults: jerk-limited, cruise reached
        (0.0, 200.0, 100.0, 500.0, 300.0, 20000.0),  # acceleration-limited with a constant-acceleration phase
        (44.0, 27.0, 50.0, 1000.0, 1000.0, 10000.0),  # downward
        (5.0, 5.01, 50.0, 1000.0, 1000.0, 10000.0),  # short: the peak speed is never reached
    ],
)
def test_profile_respects_limits_and_arrives(p0, p1, v, a, d, j):
    pc = point_to_point(p0, p1, v, a, d, j)
    t, p, vel, acc = _kinematics(pc)
    assert p[0] == pytest.approx(p0, abs=1e-12)
    assert p[-1] == pytest.approx(p1, abs=1e-12)
    assert np.max(np.abs(vel)) <= v * 1.001
    assert np.max(np.abs(acc[5:-5])) <= max(a, d) * 1.01
    jerk = np.diff(acc[5:-5]) / (t[1] - t[0])
    assert np.percentile(np.abs(jerk), 99) <= j * 1.05
    # monotonic: a point-to-point move never overshoots or reverses
    s = np.sign(p1 - p0)
    assert np.all(np.diff(p) * s >= -1e-12)


def test_long_move_cruises_at_the_velocity_and_takes_the_expected_time():
    v, a, j = 20.0, 200.0, 2000.0
    pc = point_to_point(0.0, 100.0, v, a, a, j)
    _, _, vel, _ = _kinematics(pc)
    assert np.max(vel) == pytest.approx(v, rel=1e-3)
    # S-ramp to 20 mm/s with a = 200, j = 2000: t = v/a + a/j = 0.2 s covering v·t/2 = 2 mm, twice
    assert pc.duration == pytest.approx((100.0 - 4.0) / v + 2 * 0.2, rel=1e-6)


@settings(max_examples=60, deadline=None)
@given(
    p0=st.floats(-50, 250),
    dist=st.floats(-200, 200).filter(lambda x: abs(x) > 1e-6),
    v=st.floats(0.5, 300),
    a=st.floats(10, 20000),
    j=st.floats(100, 1e6),
)
def test_any_profile_arrives_at_rest_without_exceeding_velocity(p0, dist, v, a, j):
    pc = point_to_point(p0, p0 + dist, v, a, a, j)
    p, vel, acc = pc.evaluate(np.array([pc.duration, pc.duration + 1.0]))
    assert p[0] == pytest.approx(p0 + dist, abs=1e-9)
    assert abs(vel[0]) < 1e-9 and abs(acc[0]) < 1e-9
    taus = np.linspace(0, pc.duration, 2001)
    _, vv, _ = pc.evaluate(taus)
    assert np.max(np.abs(vv)) <= v * (1 + 1e-9)


def test_stop_decelerates_to_rest_within_the_stopping_distance():
    sp = stop(50.0, 30.0, 600.0, 6000.0)
    p, v, _ = sp.evaluate(sp.duration)
    assert v[0] == pytest.approx(0.0, abs=1e-9)
    # symmetric S-ramp: distance = v0 · T / 2
    assert p[0] - 50.0 == pytest.approx(30.0 * sp.duration / 2, rel=1e-9)
