"""How much memory ``analyze``'s row work takes, in million-row arrays (issue 16 goal 5).

In a fresh ``axiscal analyze`` every new million-row array is 8 MB of fresh pages to fault
in (2 000 page faults, 0.01–0.2 s of system time on the shared 2-core machine): the peak
of numpy's allocations (tracemalloc sees them) over the row work is what it costs. Bounds
in float64 words per row, measured: before 4.4 / 4.1 / 4.0, now 1.25 / 3.3 / 3.0.
"""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest

from axiscal.evaluation.plausible import check_points
from axiscal.evaluation.points import distinct_index, make_points

N_TARGETS, N_RUNS = 200, 250  # 100 000 rows


def _columns() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    t = np.repeat(np.linspace(10.0, 500.0, N_TARGETS), 2 * N_RUNS)
    run = np.tile(np.repeat(np.arange(1, N_RUNS + 1), 2), N_TARGETS)
    up = np.tile([True, False], N_TARGETS * N_RUNS)
    order = np.random.default_rng(4).permutation(t.size)  # capture order, not sorted by target
    dev = np.random.default_rng(5).normal(0, 1, t.size)
    return t[order], run[order], up[order], dev


def _peak_words_per_row(f, rows: int) -> float:
    tracemalloc.start()
    try:
        tracemalloc.reset_peak()
        f()
        return tracemalloc.get_traced_memory()[1] / rows / 8
    finally:
        tracemalloc.stop()


@pytest.mark.parametrize("step, bound", [("distinct_index", 1.5), ("make_points", 3.6), ("check_points", 3.5)])
def test_the_row_work_makes_few_million_row_arrays(step: str, bound: float):
    t, run, up, dev = _columns()
    if step == "distinct_index":
        words = _peak_words_per_row(lambda: distinct_index(t), t.size)  # the row index only, written over its buckets
    elif step == "make_points":
        words = _peak_words_per_row(lambda: make_points(t, run, up, dev), t.size)
    else:
        pts = make_points(t, run, up, dev)
        words = _peak_words_per_row(lambda: check_points(pts, max_deviation_um=1000.0), t.size)
    assert words <= bound
