"""Resolve a test program into the exact list of moves, before anything moves.

Pure functions: the plan is checked against the soft limits as a whole, published in
the run-start document, and executed move by move. Every capture's direction is the
direction of the move that reached it, fixed here rather than guessed later.
"""

from __future__ import annotations

import numpy as np

from axiscal.schemas import FieldError, PlannedMove, TargetList, TargetRange, TestProgram


def resolve_targets(program: TestProgram) -> list[float]:
    """Target positions in mm, ascending, with the reproducible random offsets applied.

    Offsets apply to the inner targets only so the measured travel keeps its ends.
    """
    t = program.targets
    if isinstance(t, TargetList):
        return sorted(float(x) for x in t.positions_mm)
    assert isinstance(t, TargetRange)
    base = np.linspace(t.first_mm, t.last_mm, t.count)
    if t.random_offset_mm > 0 and t.count > 2:
        rng = np.random.default_rng(t.seed)
        base[1:-1] += rng.uniform(-t.random_offset_mm, t.random_offset_mm, t.count - 2)
    return [round(float(x), 6) for x in base]


def _mv(pos: float, frm: float, capture: bool, idx: int | None = None, run: int | None = None) -> PlannedMove:
    return PlannedMove(
        position_mm=pos,
        direction="up" if pos >= frm else "down",
        capture=capture,
        target_index=idx,
        run=run,
    )


def build_plan(program: TestProgram, targets: list[float]) -> list[PlannedMove]:
    """Every move of the test after the datum, in order (design §3).

    The plan starts at the datum (the first target, reached from below).
    """
    lo = targets[0] - program.overrun_mm
    hi = targets[-1] + program.overrun_mm
    n = program.runs
    moves: list[PlannedMove] = []
    here = targets[0]

    def go(pos: float, capture: bool = False, idx: int | None = None, run: int | None = None) -> None:
        nonlocal here
        mv = _mv(pos, here, capture, idx, run)
        if capture and program.overrun_mm == 0 and pos == here:
            mv = PlannedMove(position_mm=pos, direction=moves[-1].direction if moves else "up", capture=True, target_index=idx, run=run)
        moves.append(mv)
        here = pos

    if program.sequence == "linear":
        for run in range(1, n + 1):
            if program.execution == "bidirectional" or program.unidirectional_direction == "up":
                go(lo)
                for i, x in enumerate(targets):
                    go(x, True, i, run)
            if program.execution == "bidirectional" or program.unidirectional_direction == "down":
                go(hi)
                for i in range(len(targets) - 1, -1, -1):
                    go(targets[i], True, i, run)
    else:  # pendulum
        go(lo)
        last = len(targets) - 1
        for i, x in enumerate(targets):
            for run in range(1, n + 1):
                go(x, True, i, run)  # up: from the previous target (or the overrun) below
                if i == 0:
                    go(lo)
                else:
                    go(targets[i - 1], True, i - 1, run)  # down: from target i above
            if i == last:
                for run in range(1, n + 1):
                    go(hi)
                    go(x, True, i, run)  # down: from the overrun above
    return moves


def captures(plan: list[PlannedMove]) -> list[PlannedMove]:
    return [m for m in plan if m.capture]


def check_limits(plan: list[PlannedMove], targets: list[float], limits: tuple[float, float], where: str = "job.program") -> list[FieldError]:
    """Every planned position inside the soft limits, or one error per offending position."""
    left, right = limits
    errs: list[FieldError] = []
    seen: set[float] = set()
    for m in plan:
        p = m.position_mm
        if p in seen:
            continue
        seen.add(p)
        if p < left or p > right:
            what = f"target {p:g} mm" if m.capture else f"overrun point {p:g} mm"
            field = f"{where}.targets" if m.capture else f"{where}.overrun_mm"
            errs.append(FieldError(field=field, reason=f"{what} is outside the soft limits [{left:g}, {right:g}] mm of the controller"))
    return errs
