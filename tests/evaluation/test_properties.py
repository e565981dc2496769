"""Hypothesis properties of the ISO 230-2 figures (issue 2, "Must hold")."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from axiscal.evaluation import evaluate, make_points

REL = 1e-9


@st.composite
def tables(draw, bidirectional: bool = True):
    m = draw(st.integers(2, 6))
    n = draw(st.integers(2, 5))
    targets = draw(st.lists(st.integers(-5000, 5000), min_size=m, max_size=m, unique=True))
    targets = [t / 10.0 for t in targets]
    dirs = (True, False) if bidirectional else (draw(st.booleans()),)
    dev = st.floats(-200, 200, allow_nan=False, allow_infinity=False)
    rows = [(t, j, u, draw(dev)) for t in targets for j in range(n) for u in dirs]
    return rows


def to_points(rows):
    t, r, u, x = zip(*rows)
    return make_points(np.array(t), np.array(r), np.array(u), np.array(x))


def close(a: float, b: float, scale: float = 200.0) -> bool:
    return abs(a - b) <= 1e-9 * scale


@settings(max_examples=150, deadline=None)
@given(tables())
def test_orderings(rows) -> None:
    m = evaluate(to_points(rows)).metrics
    eps = 1e-9
    assert m["M"] <= m["E"] + eps
    assert m["E_up"] <= m["E"] + eps and m["E_down"] <= m["E"] + eps
    assert m["R_up"] <= m["R"] + eps and m["R_down"] <= m["R"] + eps
    assert m["A"] >= m["E"] - eps
    assert m["A_up"] >= m["E_up"] - eps and m["A_down"] >= m["E_down"] - eps
    assert m["B"] >= abs(m["B_mean"]) - eps


@settings(max_examples=100, deadline=None)
@given(tables(), st.randoms(use_true_random=False))
def test_row_order_does_not_matter(rows, rnd) -> None:
    a = evaluate(to_points(rows))
    shuffled = list(rows)
    rnd.shuffle(shuffled)
    b = evaluate(to_points(shuffled))
    for k in a.metrics:
        assert close(a.metrics[k], b.metrics[k]), k
    for k in a.positions:
        np.testing.assert_allclose(a.positions[k], b.positions[k], rtol=0, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(tables(), st.floats(-500, 500, allow_nan=False))
def test_constant_offset_shifts_means_only(rows, c) -> None:
    a = evaluate(to_points(rows))
    b = evaluate(to_points([(t, j, u, x + c) for t, j, u, x in rows]))
    for k in ("E", "E_up", "E_down", "R", "R_up", "R_down", "A", "A_up", "A_down", "B", "M", "B_mean"):
        assert close(a.metrics[k], b.metrics[k], scale=1000.0), k
    for k in ("mean_up_um", "mean_down_um", "mean_um"):
        np.testing.assert_allclose(b.positions[k], a.positions[k] + c, rtol=0, atol=1e-9 * 1000)
    for k in ("s_up_um", "s_down_um", "B_um", "R_um"):
        np.testing.assert_allclose(b.positions[k], a.positions[k], rtol=0, atol=1e-9 * 1000)


@settings(max_examples=60, deadline=None)
@given(tables(bidirectional=False))
def test_unidirectional_orderings(rows) -> None:
    res = evaluate(to_points(rows))
    (d,) = res.directions
    m = res.metrics
    assert set(m) == {f"A_{d}", f"E_{d}", f"R_{d}"}
    assert m[f"A_{d}"] >= m[f"E_{d}"] - 1e-9


@pytest.mark.parametrize("scale", [1e-3, 1.0, 1e3])
def test_scaling_deviations_scales_figures(scale: float) -> None:
    rows = [(t, j, u, ((t * 7 + j * 3 + (5 if u else 0)) % 11) - 5.0) for t in (1.0, 2.0, 3.5) for j in range(4)
            for u in (True, False)]
    a = evaluate(to_points(rows)).metrics
    b = evaluate(to_points([(t, j, u, x * scale) for t, j, u, x in rows])).metrics
    for k in a:
        assert b[k] == pytest.approx(a[k] * scale, rel=1e-12, abs=1e-15)
