"""Big points tables (Parquet, polars CSV) read without per-row Python (issue 16): the same
figures and the same refusals as the previous per-row path.

The previous implementation is the reference: text columns as numpy arrays of Python
strings (``parse_directions``' per-row path, which :func:`as_points` on a mapping still
takes) and the plausibility slope as one masked ``np.median`` per target.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pytest

from axiscal.evaluation import InputError, as_points, load_points
from axiscal.evaluation import points as points_mod
from axiscal.evaluation.analysis import analyze
from axiscal.evaluation.outputs import summary_document
from axiscal.evaluation.plausible import reading_slope


def _table(n_targets: int = 120, n_runs: int = 110, seed: int = 3) -> dict[str, np.ndarray]:
    """A bidirectional test, rows shuffled, direction words in several spellings."""
    rng = np.random.default_rng(seed)
    t = np.repeat(np.linspace(-20.0, 180.0, n_targets), 2 * n_runs)
    run = np.tile(np.repeat(np.arange(1, n_runs + 1), 2), n_targets)
    up = np.tile([True, False], n_targets * n_runs)
    words = np.where(up, rng.choice(["up", "UP", "+", " forward"], t.size), rng.choice(["down", "-", "Backward"], t.size))
    dev = 2.0 * np.sin(t / 11.0) + np.where(up, 0.0, 8.0) + rng.normal(0, 0.8, t.size)
    order = rng.permutation(t.size)
    return {"target_mm": t[order], "run": run[order], "direction": words[order], "actual_mm": (t + dev / 1000.0)[order],
            "air_temp_c": (20.1 + rng.normal(0, 0.01, t.size))[order]}


def _previous(cols: dict[str, np.ndarray]) -> dict:
    """The figures through the per-row path: text as numpy str arrays, one object per row."""
    obj = {k: (v.astype(object) if v.dtype.kind == "U" else v) for k, v in cols.items()}
    return summary_document(analyze(as_points(obj)))


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> tuple[dict[str, np.ndarray], Path, Path]:
    cols = _table(60, 40)
    d = tmp_path_factory.mktemp("big")
    pq, csv = d / "p.parquet", d / "p.csv"
    pl.DataFrame(cols).write_parquet(pq, row_group_size=5000)  # several row groups: several dictionaries
    pl.DataFrame(cols).write_csv(csv, float_precision=12)
    return cols, pq, csv


@pytest.fixture(autouse=True)
def _polars_csv(monkeypatch):
    monkeypatch.setattr(points_mod, "BIG_CSV_BYTES", 10_000)  # these CSV files go through polars too


def _without_source(doc: dict) -> dict:
    return {k: v for k, v in doc.items() if k not in ("source", "import")}  # how it was read differs by design


def test_parquet_and_polars_csv_give_the_per_row_path_s_figures(files):
    cols, pq, csv = files
    want = _without_source(_previous(cols))
    assert _without_source(summary_document(analyze(pq))) == want
    csv_cols = pl.read_csv(csv).to_dict(as_series=False)
    want_csv = _without_source(_previous({k: np.asarray(v) for k, v in csv_cols.items()}))
    assert _without_source(summary_document(analyze(csv))) == want_csv


def test_text_columns_are_codes_not_a_python_string_per_row(files):
    _, pq, csv = files
    for path in (pq, csv):
        t = points_mod.read_raw(path)
        col = t.columns["direction"]
        assert isinstance(col, points_mod._TextColumn) and len(col.words) == 7 and len(col) == t.n_rows


@pytest.mark.parametrize("bad, where", [("sideways", 1234), (None, 777), ("", 4321)])
def test_a_bad_direction_is_refused_naming_the_row_the_per_row_path_names(tmp_path, bad, where):
    cols = _table(40, 60)
    words = cols["direction"].astype(object)
    words[where] = bad
    words[where + 5] = "zzz" if bad is not None else words[where + 5]  # a second bad word sorts later
    with pytest.raises(InputError) as previous:
        as_points({**cols, "direction": words})
    p = tmp_path / "bad.parquet"
    pl.DataFrame({**cols, "direction": list(words)}).write_parquet(p, row_group_size=100)
    with pytest.raises(InputError) as coded:
        load_points(p)
    assert str(coded.value).replace(f"{p}: ", "") == str(previous.value)


def test_a_duplicate_row_is_refused_naming_the_rows_the_lexsort_names(tmp_path):
    cols = _table(30, 3)
    cols["run"][10], cols["target_mm"][10], cols["direction"][10] = cols["run"][20], cols["target_mm"][20], cols["direction"][20]
    p = tmp_path / "dup.parquet"
    pl.DataFrame(cols).write_parquet(p)
    with pytest.raises(InputError, match=r"row \d+: duplicates row \d+ \(target .* mm, run \d+, (up|down)\)") as e:
        load_points(p)
    with pytest.raises(InputError) as previous:
        as_points({k: (v.astype(object) if v.dtype.kind == "U" else v) for k, v in cols.items()})
    assert str(e.value).replace(f"{p}: ", "") == str(previous.value)


def _previous_slope(target_mm: np.ndarray, actual_mm: np.ndarray) -> float | None:
    uniq, inv = np.unique(target_mm, return_inverse=True)
    if uniq.size < 2:
        return None
    med = np.array([np.median(actual_mm[inv == k]) for k in range(uniq.size)])
    return float(np.median(np.diff(med) / np.diff(uniq)))


def test_the_plausibility_slope_is_the_per_target_median_slope():
    rng = np.random.default_rng(11)
    for trial in range(200):
        t = np.repeat(rng.uniform(-50, 200, int(rng.integers(1, 30))).round(3), int(rng.integers(1, 9)))
        if trial % 2:  # unequal counts per target
            keep = rng.random(t.size) > 0.3
            t = t[keep] if keep.any() else t
        a = t * rng.uniform(0.5, 1.5) + rng.normal(0, 0.01, t.size)
        p = rng.permutation(t.size)
        assert reading_slope(t[p], a[p]) == _previous_slope(t[p], a[p])
    assert reading_slope(np.empty(0), np.empty(0)) is None


def _cases(rng: np.random.Generator) -> list[np.ndarray]:
    """Targets as tests have them (even grids, uneven ones, rounded, shuffled) and the corners."""
    cases = [np.repeat(np.linspace(10.0, 460.0, 300), 7), np.array([0.0, -0.0, 1.0, 1.0]), np.array([-0.0, -0.0, 5.0]),
             np.empty(0), np.array([2.5]),
             np.array([3.0] * 4), np.array([1e-300, 2e-300, 1e300]), np.array([0.0, 1e-6, 1e6]), np.array([-5.5, 7.25])]
    for _ in range(300):
        k = int(rng.integers(1, 60))
        c = rng.uniform(-1e3, 1e3, k)
        if rng.random() < 0.5:
            c = np.round(c, int(rng.integers(0, 7)))
        cases.append(c[rng.integers(0, k, int(rng.integers(1, 500)))])
    return [c[rng.permutation(c.size)] for c in cases]


def test_distinct_index_is_np_unique_with_its_inverse():
    rng = np.random.default_rng(16)
    for c in _cases(rng):
        uniq, index = points_mod.distinct_index(c)
        want_u, want_i = np.unique(c, return_inverse=True)
        assert np.array_equal(uniq, want_u) and np.array_equal(np.signbit(uniq), np.signbit(want_u))
        assert np.array_equal(index, want_i.reshape(-1)) and index.dtype == want_i.dtype


def test_the_medians_without_np_median_are_np_median_s():
    from axiscal.evaluation.plausible import median, row_medians

    rng = np.random.default_rng(17)
    for _ in range(300):
        a = rng.normal(size=(int(rng.integers(1, 20)), int(rng.integers(1, 12))))
        a = np.round(a, 1) if rng.random() < 0.3 else a
        kept = a.copy()
        assert np.array_equal(row_medians(a), np.median(a, axis=1))
        assert np.array_equal(a, kept)  # the caller's array as it was
        assert np.array_equal(row_medians(a.copy(), overwrite=True), np.median(a, axis=1))
        assert np.array_equal(row_medians(a.T.copy().T, overwrite=True), np.median(a, axis=1))  # not C-ordered
        assert median(a.reshape(-1)) == float(np.median(a))
    assert np.isnan(median(np.array([1.0, np.nan, 2.0])))


def test_a_ragged_big_csv_is_one_line_not_a_traceback(tmp_path: Path):
    """Before: polars' ComputeError escaped (a traceback); now the reader's reason, naming the row."""
    rows = "".join(f"1,{r},{d},1.00{r % 7}\n" for r in range(1, 400) for d in ("up", "down"))  # above BIG_CSV_BYTES here
    p = tmp_path / "ragged.csv"
    p.write_text("target_mm,run,direction,actual_mm\n" + rows + "2,1,up,2.001,7\n" + rows.replace("1,", "3,", 1))
    with pytest.raises(InputError, match=r"not a readable CSV file \(.*Expected 4 columns, got 5: 2,1,up,2.001,7"):
        load_points(p)
