"""A Parquet points table read by the reader ``pq.ParquetFile`` wraps, without ``pyarrow.parquet``
and its ``pyarrow.fs`` import (issue 16 goal 5): the same tables and refusals as through
``pq.ParquetFile``."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from axiscal.evaluation import InputError, load_points
from axiscal.evaluation import points as points_mod

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def _through_parquet_file(path: Path) -> tuple[list[str], pa.Table]:
    """What ``_read_parquet`` read before: pq.ParquetFile, the evaluated columns, text as dictionaries."""
    schema = pq.ParquetFile(path).schema_arrow
    wanted = [f.name for f in schema if points_mod._wanted(f.name)]
    text = [f.name for f in schema if f.name in wanted and points_mod._is_text(f.type)]
    return [f.name for f in schema], pq.ParquetFile(path, read_dictionary=text).read(columns=wanted, use_threads=False)


def test_the_lean_reader_reads_what_parquet_file_reads(tmp_path: Path):
    shutil.copy(EXAMPLES / "points-10x5.parquet", tmp_path / "example.parquet")
    rng = np.random.default_rng(6)
    n = 4000
    pq.write_table(pa.table({
        "note": pa.array(["x"] * n), "Target_MM": np.repeat(np.linspace(0, 90, 40), n // 40),
        "run": pa.array(np.tile(np.arange(1, 51), n // 50), pa.int32()),
        "direction": pa.array(np.tile(["up", "down"], n // 2)).dictionary_encode(),
        "actual_mm": rng.normal(size=n), "air_temp_c": pa.array([None] * n, pa.float64()),
        "nested": pa.array([{"a": 1}] * n)}), tmp_path / "mixed.parquet", row_group_size=1000)
    for path in sorted(tmp_path.glob("*.parquet")):
        names, table = points_mod._parquet_columns(path)
        want_names, want = _through_parquet_file(path)
        assert names == want_names and table.schema == want.schema and table.equals(want)
        assert table.column(0).num_chunks == want.column(0).num_chunks


def test_a_bad_parquet_file_is_refused_with_parquet_file_s_reason(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    bad = tmp_path / "bad.parquet"
    bad.write_bytes(b"PAR1" + b"\0" * 64)
    with pytest.raises(InputError) as now:
        load_points(bad)
    monkeypatch.setattr(points_mod, "_parquet_columns", lambda path: 1 / 0)  # straight to pq.ParquetFile
    with pytest.raises(InputError) as before:
        load_points(bad)
    assert str(now.value) == str(before.value) and "not a readable Parquet file" in str(now.value)
