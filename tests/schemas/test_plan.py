"""The resolved plan: sequences of design §3, explicit directions, limit checks."""

from __future__ import annotations

from collections import Counter

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import axiscal.schemas as s
from axiscal.daemon.sequencer.plan import build_plan, captures, check_limits, resolve_targets

SEED_TARGETS = [10, 27, 44, 61, 78, 95, 112, 129, 146, 163]


def program(**kw) -> s.TestProgram:
    kw.setdefault("targets", s.TargetList(positions_mm=SEED_TARGETS))
    return s.TestProgram(**kw)


def replay_directions(plan, start):
    """Independent check: the direction of each capture is the sign of the move that reached it."""
    here, out = start, []
    for m in plan:
        if m.capture:
            out.append("up" if m.position_mm > here else "down")
        here = m.position_mm
    return out


@pytest.mark.parametrize("sequence", ["linear", "pendulum"])
def test_every_target_is_captured_n_times_per_direction(sequence):
    p = program(sequence=sequence, runs=5)
    t = resolve_targets(p)
    caps = captures(build_plan(p, t))
    assert len(caps) == 100
    counts = Counter((c.target_index, c.direction) for c in caps)
    assert set(counts.values()) == {5} and len(counts) == 20
    runs = Counter((c.target_index, c.direction, c.run) for c in caps)
    assert set(runs.values()) == {1}


@pytest.mark.parametrize("sequence", ["linear", "pendulum"])
def test_recorded_direction_is_the_direction_of_the_last_move(sequence):
    p = program(sequence=sequence, runs=3, overrun_mm=2.0)
    t = resolve_targets(p)
    plan = build_plan(p, t)
    assert [m.direction for m in plan if m.capture] == replay_directions(plan, t[0])


def test_linear_cycle_order():
    p = program(targets=s.TargetList(positions_mm=[0, 10, 20]), runs=2, overrun_mm=1)
    plan = build_plan(p, resolve_targets(p))
    assert [(m.position_mm, m.capture) for m in plan[:8]] == [
        (-1, False), (0, True), (10, True), (20, True), (21, False), (20, True), (10, True), (0, True)
    ]


def test_pendulum_cycle_order():
    p = program(targets=s.TargetList(positions_mm=[0, 10, 20]), runs=2, overrun_mm=1, sequence="pendulum")
    plan = build_plan(p, resolve_targets(p))
    got = [(m.position_mm, m.direction if m.capture else "-") for m in plan]
    assert got == [
        (-1, "-"), (0, "up"), (-1, "-"), (0, "up"), (-1, "-"),
        (10, "up"), (0, "down"), (10, "up"), (0, "down"),
        (20, "up"), (10, "down"), (20, "up"), (10, "down"),
        (21, "-"), (20, "down"), (21, "-"), (20, "down"),
    ]


def test_unidirectional_down_only_captures_down():
    p = program(runs=3, execution="unidirectional", unidirectional_direction="down")
    caps = captures(build_plan(p, resolve_targets(p)))
    assert {c.direction for c in caps} == {"down"} and len(caps) == 30


def test_random_offsets_are_reproducible_and_keep_the_ends():
    p = program(targets=s.TargetRange(first_mm=10, last_mm=163, count=10, random_offset_mm=3, seed=42))
    a, b = resolve_targets(p), resolve_targets(p)
    assert a == b and a[0] == 10 and a[-1] == 163
    assert a == sorted(a)
    uniform = [10 + 17 * i for i in range(10)]
    assert any(abs(x - u) > 1e-6 for x, u in zip(a, uniform))
    assert all(abs(x - u) <= 3 for x, u in zip(a, uniform))


def test_limit_check_names_targets_and_overrun_points():
    p = program(overrun_mm=5)
    t = resolve_targets(p)
    errs = check_limits(build_plan(p, t), t, (6.0, 165.0))
    reasons = " ".join(e.reason for e in errs)
    assert "overrun point 5 mm" in reasons and "overrun point 168 mm" in reasons
    assert {e.field for e in errs} == {"job.program.overrun_mm"}
    errs = check_limits(build_plan(p, t), t, (20.0, 200.0))
    assert any(e.field == "job.program.targets" and "target 10 mm" in e.reason for e in errs)
    assert check_limits(build_plan(p, t), t, (0.0, 200.0)) == []


@settings(max_examples=60, deadline=None)
@given(
    targets=st.lists(st.floats(-500, 500, allow_nan=False), min_size=2, max_size=8, unique=True),
    runs=st.integers(2, 4),
    sequence=st.sampled_from(["linear", "pendulum"]),
    overrun=st.floats(0.1, 5),
)
def test_plan_properties(targets, runs, sequence, overrun):
    targets = sorted(targets)
    if min(b - a for a, b in zip(targets, targets[1:])) < 1e-6:
        return
    p = program(targets=s.TargetList(positions_mm=targets), runs=runs, sequence=sequence, overrun_mm=overrun)
    t = resolve_targets(p)
    plan = build_plan(p, t)
    caps = captures(plan)
    assert len(caps) == 2 * runs * len(t)
    assert [m.direction for m in caps] == replay_directions(plan, t[0])
    assert min(m.position_mm for m in plan) >= t[0] - overrun - 1e-9
    assert max(m.position_mm for m in plan) <= t[-1] + overrun + 1e-9
