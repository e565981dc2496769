"""A big CSV read with a type for each evaluated column (issue 16 goal 5): pyarrow then frees
each parsed block once converted (45 instead of 93 MB for a million rows). Where a typed read
could differ from inference, the file is read as before — the same points, the same refusals."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from axiscal.evaluation import InputError, load_points
from axiscal.evaluation import points as points_mod

ROWS = [(t, r, d) for t in (10.0, 20.5, 31.0) for r in (1, 2, 3) for d in ("up", "down")]


def _csv(tmp_path: Path, header: str, rows: list[str], name: str = "p.csv") -> Path:
    p = tmp_path / name
    p.write_text(header + "\n" + "".join(r + "\n" for r in rows))
    return p


def _plain(extra: str = "") -> tuple[str, list[str]]:
    rows = [f"{t},{r},{d},{t + 0.001 * r + (0.004 if d == 'down' else 0):.4f},20.1{extra}" for t, r, d in ROWS]
    return "target_mm,run,direction,actual_mm,air_temp_c" + (",note" if extra else ""), rows


def _both(path: Path, monkeypatch: pytest.MonkeyPatch):
    """(points or error text) read as now, and read inferring every type (the reader before)."""
    def load():
        try:
            pts = load_points(path)
        except InputError as exc:
            return str(exc)
        return {k: getattr(pts, k) for k in ("target_mm", "run", "up", "deviation_um")} | dict(pts.extra)

    monkeypatch.setattr(points_mod, "BIG_CSV_BYTES", 10)  # these files go through pyarrow
    now = load()
    with monkeypatch.context() as m:
        m.setattr(points_mod, "_csv_types", lambda header: {})
        before = load()
    return now, before


def _same(a, b) -> None:
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    assert a.keys() == b.keys()
    for k in a:
        assert a[k].dtype == b[k].dtype and np.array_equal(a[k], b[k], equal_nan=True), k


def test_a_plain_big_csv_is_read_typed_without_the_columns_it_ignores(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    import pyarrow.csv as pacsv

    seen = []
    real = pacsv.read_csv
    monkeypatch.setattr(pacsv, "read_csv", lambda *a, **k: seen.append(k["convert_options"]) or real(*a, **k))
    header, rows = _plain(",junk")
    path = _csv(tmp_path, header, rows)
    now, before = _both(path, monkeypatch)
    _same(now, before)
    typed = seen[0]
    assert typed.include_columns == ["target_mm", "run", "direction", "actual_mm", "air_temp_c"]  # not "note"
    assert {k: str(v) for k, v in typed.column_types.items()} == {
        "target_mm": "double", "run": "int64", "direction": "dictionary<values=string, indices=int32, ordered=0>",
        "actual_mm": "double", "air_temp_c": "double"}


@pytest.mark.parametrize("case", ["float runs", "numeric directions", "1.0 directions", "numeric, one missing",
                                  "a missing direction", "an unknown direction",
                                  "an empty required column", "an empty optional column", "true in a number column",
                                  "text late in a number column", "integer targets", "blanks around names"])
def test_where_a_typed_read_could_differ_it_gives_what_inference_gave(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                                       case: str):
    header, rows = _plain()
    cells = [r.split(",") for r in rows]
    if case == "float runs":
        for c in cells:
            c[1] = f"{c[1]}.0"
    elif case == "numeric directions":
        for c in cells:
            c[2] = "1" if c[2] == "up" else "-1"
    elif case == "1.0 directions":  # inference: numbers, +1.0 is up; as words: unknown
        for c in cells:
            c[2] = "1.0" if c[2] == "up" else "-1.0"
    elif case == "numeric, one missing":  # inference: a number column, the empty cell NaN ('nan'); as words: empty
        for c in cells:
            c[2] = "1" if c[2] == "up" else "-1"
        cells[7][2] = ""
    elif case == "a missing direction":
        cells[7][2] = ""
    elif case == "an unknown direction":
        cells[7][2] = "sideways"
    elif case == "an empty required column":
        for c in cells:
            c[3] = ""
    elif case == "an empty optional column":
        for c in cells:
            c[4] = ""
    elif case == "true in a number column":
        for k, c in enumerate(cells):
            c[4] = "true" if k % 2 else "false"
    elif case == "text late in a number column":
        cells[-1][3] = "oops"
    elif case == "integer targets":
        for c in cells:
            c[0] = str(int(float(c[0])))
            c[3] = f"{float(c[3]) - 0.5 * (float(c[0]) == 20):.4f}"
    elif case == "blanks around names":
        header = " Target_mm ,run,direction,actual_mm,AIR_TEMP_C"
    path = _csv(tmp_path, header, [",".join(c) for c in cells])
    now, before = _both(path, monkeypatch)
    _same(now, before)
