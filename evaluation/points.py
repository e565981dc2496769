"""The points table: one row per captured approach, normalised to numpy arrays.

The columns are those of the run's points table (:data:`axiscal.schemas.tables.POINTS`,
the one column list: its ``role`` says which the evaluation reads, its ``aliases`` the
other spellings a file may use); names are matched case-insensitively, surrounding
blanks ignored:

========================  ==========================================================
``target_mm``             nominal target position P_i (mm)
``run``                   run (cycle) number, any integers
``direction``             ``up``/``down``, ``+``/``-``, ``forward``/``backward`` (any case)
``actual_mm``             interferometer reading P_ij; deviation = actual − target
``deviation_um``          or the deviation x_ij directly (wins if both are given)
========================  ==========================================================

Optional numeric columns are kept when present (:data:`OPTIONAL_COLUMNS`, from the
descriptor): the three channels ``ch1_mm ch2_mm ch3_mm``, ``pitch_urad``/``yaw_urad``,
``air_temp_c``, ``pressure_pa``, ``humidity_pct``, ``wavelength_nm``,
``material_temp_c``, ``time_s``. Other columns are ignored. A daemon's run is evaluated
from its stored table (:mod:`axiscal.store.tables` maps its points to these columns).

Small CSV files are parsed with the standard library (importing pyarrow costs ~0.1 s,
more than the whole evaluation of a normal test); large CSV and Parquet files go
through pyarrow (its import costs less than polars', issue 16). Separator, decimal mark and BOM are found from the content
(:mod:`.csvdialect`, e.g. a German Excel's ``;`` + decimal comma) the same way for both;
``Points.read_as`` records what was found. A file is then checked for plausibility
(:mod:`.plausible`: units, a stuck axis, deviations above a bound).
"""

from __future__ import annotations

import csv
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from axiscal.schemas.tables import POINTS

from .csvdialect import Dialect, check_unique, header_fields, not_text_reason, read_sample, sniff
from .errors import InputError

REQUIRED = tuple(c.name for c in POINTS if c.role == "required")
#: (the readings, the deviations): one of them is required; the deviation wins if both are given
ACTUAL, DEVIATION = (c.name for c in POINTS if c.role == "position")

#: canonical name -> accepted spellings (lower case)
OPTIONAL_COLUMNS: dict[str, tuple[str, ...]] = {c.name: (c.name, *c.aliases) for c in POINTS if c.role == "optional"}

#: every spelling of a column the evaluation reads (lower case): the others are not converted (or not read at all)
_WANTED = frozenset((*REQUIRED, ACTUAL, DEVIATION, *(s for spellings in OPTIONAL_COLUMNS.values() for s in spellings)))

_UP_WORDS = {"up", "+", "forward", "↑", "+1", "1"}
_DOWN_WORDS = {"down", "-", "backward", "↓", "-1"}

#: Files above this size are parsed by pyarrow instead of the csv module.
BIG_CSV_BYTES = 2_000_000

#: Targets closer than this (mm) are one target (absorbs float noise like 27.000000001).
TARGET_DECIMALS = 6


#: Default plausibility bound on |deviation| (µm): 1 mm, see :mod:`.plausible`.
MAX_DEVIATION_UM = 1000.0


@dataclass(frozen=True, slots=True)
class ReadOptions:
    """How a file is read: ``separator``/``decimal`` override the detection (None: detect);
    ``max_deviation_um`` is the plausibility bound on |actual − target| (µm), checked on
    the readings signed with ``beam_sign`` about ``datum_mm`` (as the analysis will sign them)."""

    separator: str | None = None
    decimal: str | None = None
    max_deviation_um: float = MAX_DEVIATION_UM
    beam_sign: int = 1
    datum_mm: float = 0.0


@dataclass(frozen=True, slots=True, eq=False)
class Points:
    """A validated points table. ``up`` is True for an approach in the positive direction.

    Row order is the order of the input; nothing here depends on it.
    """

    target_mm: np.ndarray
    run: np.ndarray
    up: np.ndarray
    deviation_um: np.ndarray
    extra: Mapping[str, np.ndarray] = field(default_factory=dict)
    source: str = ""
    #: how the file was read: ``format`` (csv/parquet/legacy) and, for text, the dialect
    read_as: Mapping[str, Any] = field(default_factory=dict)
    #: cache of :meth:`groups` (the target array it was computed from, the distinct targets, the rows' indices)
    _groups: Any = field(default=None, compare=False, repr=False)

    def __len__(self) -> int:
        return int(self.target_mm.shape[0])

    def groups(self) -> tuple[np.ndarray, np.ndarray]:
        """(the distinct targets in ascending order, each row's index into them):
        ``np.unique(target_mm, return_inverse=True)``, computed once per table (issue 16)."""
        cached = self._groups
        if cached is None or cached[0] is not self.target_mm:
            cached = (self.target_mm, *distinct_index(self.target_mm))
            object.__setattr__(self, "_groups", cached)
        return cached[1], cached[2]

    @property
    def actual_mm(self) -> np.ndarray:
        """target + deviation / 1000, the same floats, in one new array instead of two."""
        actual = self.deviation_um / 1000.0
        actual += self.target_mm
        return actual

    @property
    def directions(self) -> tuple[str, ...]:
        """The directions present, ``("up", "down")`` for a bidirectional test."""
        has_up = bool(self.up.any())
        has_down = bool((~self.up).any())
        return tuple(d for d, present in (("up", has_up), ("down", has_down)) if present)

    def with_deviation(self, deviation_um: np.ndarray) -> Points:
        return replace(self, deviation_um=np.asarray(deviation_um, dtype=np.float64))

    def column(self, name: str) -> np.ndarray | None:
        return self.extra.get(name)

    def to_columns(self) -> dict[str, np.ndarray]:
        """Plain columns (``direction`` as ``up``/``down`` strings), e.g. for a Parquet store."""
        cols: dict[str, np.ndarray] = {
            "target_mm": self.target_mm,
            "run": self.run,
            "direction": np.where(self.up, "up", "down"),
            "actual_mm": self.actual_mm,
            "deviation_um": self.deviation_um,
        }
        cols.update(self.extra)
        return cols


def sorted_distinct(values: np.ndarray) -> np.ndarray:
    """``np.unique(values)``, the same array, without importing ``numpy.ma``.

    numpy's ``unique`` asks ``np.ma.is_masked`` before its hash table whenever it returns the
    values alone — and that first use imports ``numpy.ma`` (9 ms CPU of a fresh ``analyze``,
    issue 16). With ``return_counts`` it skips that question; for floats it sorts either way
    (numpy 2.4 hashes integers and strings only), so the values are those of the sort. The
    counts are dropped.
    """
    return np.unique(values, return_counts=True)[0]


def distinct_index(values: np.ndarray, uniq: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(values, return_inverse=True)`` of finite floats without sorting every row.

    The distinct values come from numpy's hash-based ``np.unique`` (no inverse: no sort of
    the rows); each row's index from a bucket table when the distinct values are spread
    evenly enough (a test's targets): bucket(x) = int((x − u₀)·2/h), h the smallest gap, is
    monotonic in x and the same computation for a row and its equal distinct value, and with
    buckets h/2 wide no two distinct values share one — so the index is exact, the same
    integers as the sort's (issue 16: a million rows' sort was a fifth of ``analyze``).
    Otherwise, and when both 0.0 and −0.0 occur (np.unique keeps whichever sorts first), the
    sort itself. ``uniq``: ``np.unique(values)`` when the caller has it.
    """
    uniq = sorted_distinct(values) if uniq is None else uniq
    m = uniq.size
    if m <= 1:  # one target (or none): every row has index 0
        return uniq, np.zeros(values.shape[0], dtype=np.intp)
    zero = uniq == 0
    if zero.any():
        sign = np.signbit(values[values == 0])
        if sign.any() and not sign.all():
            uniq, inverse = np.unique(values, return_inverse=True)
            return uniq, inverse.reshape(-1)
    scale = 2.0 / float(np.min(np.diff(uniq)))
    if math.isfinite(scale) and (float(uniq[-1]) - float(uniq[0])) * scale < 8 * m + 1024:
        u0 = uniq[0]
        ub = ((uniq - u0) * scale).astype(np.intp)
        if (np.diff(ub) > 0).all():
            table = np.zeros(int(ub[-1]) + 1, dtype=np.intp)
            table[ub] = np.arange(m, dtype=np.intp)
            b = np.subtract(values, u0)
            b *= scale
            # one million-row array for the whole look-up (issue 16): the buckets cast in place
            # (``astype(np.intp)``'s truncation; numpy assigns overlapping arrays as if copied),
            # then their indices written over them (every bucket is in the table, so "clip"
            # clips nothing; it only spares take() its buffered copy for out=)
            bucket = b.view(np.intp)
            np.copyto(bucket, b, casting="unsafe")
            return uniq, np.take(table, bucket, out=bucket, mode="clip")
    uniq, inverse = np.unique(values, return_inverse=True)
    return uniq, inverse.reshape(-1)


# ---------------------------------------------------------------- raw tables


@dataclass(slots=True)
class _RawTable:
    """Columns as read (numpy arrays of str or numbers) plus how to name a row in errors."""

    columns: dict[str, np.ndarray]
    n_rows: int
    source: str
    where: Callable[[int], str]
    decimal: str = "."
    read_as: dict[str, Any] = field(default_factory=dict)


def _csv_where(i: int) -> str:
    return f"line {i + 2}"


def _row_where(i: int) -> str:
    return f"row {i + 1}"


def _read_small_csv(path: Path, source: str, dialect: Dialect) -> _RawTable:
    with open(path, newline="", encoding="utf-8-sig") as fh:
        reader = csv.reader(fh, delimiter=dialect.separator)
        header = next(reader, None)
        if header is None or not any(h.strip() for h in header):
            raise InputError("file is empty (no header line)", source=source)
        rows = [r for r in reader if any(c.strip() for c in r)]
    if not rows:
        raise InputError("no data rows after the header", source=source)
    width = len(header)
    for i, r in enumerate(rows):
        if len(r) != width:
            raise InputError(f"{_csv_where(i)}: {len(r)} fields, the header has {width}", source=source)
    cols = {name: np.array([r[k] for r in rows], dtype=str) for k, name in enumerate(header)}
    return _RawTable(cols, len(rows), source, _csv_where, dialect.decimal)


def _read_big_csv(path: Path, source: str, dialect: Dialect, header: Sequence[str]) -> _RawTable:
    """A big CSV file through pyarrow's multi-threaded reader (issue 16: numpy and pyarrow
    import in less time than polars, which was most of a million-row ``analyze``).

    Read as polars read it before: only an empty cell is missing (``null_values=[""]``, not
    pyarrow's list of "NA", "NaN", ...), the dialect's separator and decimal mark, text
    columns as dictionaries (a million up/down words are codes, not strings). A cell that
    does not fit its column's type (found after the first block): the file again as text,
    and the conversion names the cell (``pyarrow.csv`` ReadOptions/ParseOptions/ConvertOptions:
    https://arrow.apache.org/docs/python/csv.html)."""
    import pyarrow as pa
    import pyarrow.csv as pacsv

    parse = pacsv.ParseOptions(delimiter=dialect.separator)

    def read(as_text: bool, types: dict[str, Any] | None = None) -> Any:
        names = pacsv.open_csv(path, parse_options=parse).schema.names if as_text else None  # the header
        convert = pacsv.ConvertOptions(
            decimal_point=dialect.decimal, null_values=[""], strings_can_be_null=True, auto_dict_encode=True,
            column_types={n: pa.dictionary(pa.int32(), pa.string()) for n in names} if names else types,
            include_columns=list(types) if types else None)
        return pacsv.read_csv(path, parse_options=parse, convert_options=convert)

    types = _csv_types(header)
    table = None
    if types:
        try:
            table = read(as_text=False, types=types)
        except (pa.ArrowInvalid, pa.ArrowKeyError):
            table = None  # a cell that is not its column's type, or a header pyarrow reads otherwise: as before
        if table is not None and not _typed_as_inferred(table, list(types)):
            table = None
    try:
        try:
            if table is None:
                table = read(as_text=False)
        except pa.ArrowInvalid as exc:
            if "CSV parse error" in str(exc) or "Empty CSV file" in str(exc):
                raise
            table = read(as_text=True)  # a value that does not fit the inferred type: locate it ourselves
    except pa.ArrowInvalid as exc:
        raise InputError(f"not a readable CSV file ({str(exc).splitlines()[0]})", source=source) from None
    t = _from_table(table, source, _csv_where)
    if len(t.columns) < len(header):  # read without the columns the evaluation ignores: listed by name (errors)
        t.columns = {name: t.columns.get(name) for name in header}
    t.decimal = dialect.decimal
    return t


def _csv_types(header: Sequence[str]) -> dict[str, Any]:
    """The type of each column the evaluation reads, by its header name: text for the
    direction, integers for the run, numbers for the rest (the columns of :data:`POINTS`).

    Why (issue 16): with a type for every column it converts, pyarrow's reader frees each
    block once converted; inferring a type it keeps every parsed block to convert again
    should a later block need a wider type — 93 instead of 45 MB for a million rows, 11 000
    page faults more (``ConvertOptions.column_types`` / ``include_columns``:
    https://arrow.apache.org/docs/python/generated/pyarrow.csv.ConvertOptions.html).
    """
    import pyarrow as pa

    types: dict[str, Any] = {}
    for name in header:
        key = name.strip().lower()
        if key in _WANTED:
            types[name] = (pa.dictionary(pa.int32(), pa.string()) if key == "direction"
                           else pa.int64() if key == "run" else pa.float64())
    return types


def _typed_as_inferred(table: Any, names: list[str]) -> bool:
    """Whether the typed read is what inference would have given, so that it can stand in for it.

    A number column read as float64 holds what inference gives (int64, float64: the same
    numbers once :func:`_to_float` makes them float64) — unless every cell of a required
    column is empty (inference: a null column, refused as "empty"); a run column read as
    int64 is what inference reads; a direction column as text is, unless inference would
    read numbers (1/-1, 1.0) or a missing cell differently: accepted only when every word is
    a direction word, none a number and none missing. Anything else is read again,
    inferring, as before.
    """
    if table.column_names != names:
        return False
    for name, col in zip(names, table.columns):
        if len(col) and col.null_count == len(col) and name.strip().lower() not in OPTIONAL_COLUMNS:
            return False  # an empty optional column is NaN either way
        if name.strip().lower() == "direction":
            if col.null_count or col.num_chunks == 0:
                return False
            for chunk in col.chunks:
                if any(str(w).strip().lower() not in _UP_WORDS | _DOWN_WORDS for w in chunk.dictionary.to_pylist()):
                    return False
                if any(str(w).strip().lstrip("+-").replace(".", "", 1).isdigit() for w in chunk.dictionary.to_pylist()):
                    return False  # "1", "-1", "+1": inference reads them as numbers, parse_directions as ±1
    return True


@dataclass(frozen=True, slots=True)
class _TextColumn:
    """A text column as pyarrow read it, kept as codes into its distinct words:
    a million rows of up/down need no million Python strings (issue 16)."""

    codes: np.ndarray  #: per row, an index into ``words``; -1 where the cell is missing
    words: list[str]

    def __len__(self) -> int:
        return int(self.codes.shape[0])

    def to_numpy(self) -> np.ndarray:
        """One object per row (None where missing): for the rare text cell in a numeric column."""
        return np.array([*self.words, None], dtype=object)[self.codes]


def _text_column(column: Any) -> _TextColumn:
    """A pyarrow (chunked) string or dictionary column as :class:`_TextColumn`."""
    import pyarrow as pa

    chunks = column.chunks if isinstance(column, pa.ChunkedArray) else [column]
    if not (chunks and all(pa.types.is_dictionary(c.type) for c in chunks)):
        import pyarrow.compute as pc  # 0.1–0.3 s to import: only for a text column not read as a dictionary

        chunks = pc.dictionary_encode(pa.chunked_array(chunks, column.type)).chunks
    if len(chunks) > 1:
        chunks = pa.chunked_array(chunks).unify_dictionaries().chunks
    codes = np.concatenate([_codes(c.indices) for c in chunks]) if chunks else np.empty(0, np.int64)
    words = chunks[0].dictionary.to_pylist() if chunks else []
    return _TextColumn(codes, [str(w) for w in words])


def _codes(indices: Any) -> np.ndarray:
    """A dictionary's indices as signed integers, -1 for a null (without pyarrow.compute: its
    import costs more). Without nulls the Arrow buffer itself (int32), not an int64 copy."""
    if not indices.null_count:
        return indices.to_numpy()
    values = indices.to_numpy(zero_copy_only=False)  # with nulls: float64, NaN for a null
    return np.where(np.isnan(values), -1, values).astype(np.int64)


def _is_text(arrow_type: Any) -> bool:
    import pyarrow as pa

    if pa.types.is_dictionary(arrow_type):
        arrow_type = arrow_type.value_type
    return pa.types.is_string(arrow_type) or pa.types.is_large_string(arrow_type) or pa.types.is_string_view(arrow_type)


def _wanted(name: str) -> bool:
    """Whether the evaluation reads a column of this name (any of its spellings, any case)."""
    return str(name).strip().lower() in _WANTED


def _read_parquet(path: Path, source: str) -> _RawTable:
    """Only the columns the evaluation reads (Parquet projection), text columns straight from
    the file's dictionary pages, one file and no dataset machinery (issue 16;
    ``ParquetFile.read(columns=, use_threads=)``, read_dictionary: pyarrow docs). The columns
    are decoded on pyarrow's threads: on the quiet machine the read was the last part of
    ``analyze`` a second core could take (wall 0.348 → 0.331 s, CPU +0.012 s, 1 M rows),
    and with the C heap as its pool (``tune_process``) the threads no longer cost the
    system time they cost on mimalloc's arenas."""
    try:
        names, table = _parquet_columns(path)
    except Exception:  # anything unexpected of the lean reader: pyarrow.parquet's own, and its reason for a bad file
        import pyarrow.parquet as pq

        try:
            schema = pq.ParquetFile(path).schema_arrow
            names = [f.name for f in schema]
            wanted = [n for n in names if _wanted(n)]
            text = [f.name for f in schema if f.name in wanted and _is_text(f.type)]
            table = pq.ParquetFile(path, read_dictionary=text).read(columns=wanted, use_threads=False)
        except Exception as exc:  # pyarrow raises several types for a corrupt file
            raise InputError(f"not a readable Parquet file ({str(exc).splitlines()[0]})", source=source) from None
    t = _from_table(table, source, _row_where)
    t.columns = {name: t.columns.get(name) for name in names}  # the others by name only (errors list every column)
    return t


def _parquet_columns(path: Path) -> tuple[list[str], Any]:
    """(every column name, a table of the evaluated ones) read as ``_read_parquet`` reads them,
    by ``pyarrow._parquet.ParquetReader`` — the reader ``pq.ParquetFile`` wraps — on the path
    itself: ``pyarrow.parquet`` imports ``pyarrow.fs`` (ssl, the S3/GCS/Azure bindings) to
    resolve a path, 13 ms of a 0.4 s ``analyze`` (issue 16). A private class: any error here
    (another pyarrow, a nested column, a bad file) and the caller reads through
    ``pq.ParquetFile`` as before (test: the same tables, the same refusals)."""
    from pyarrow._parquet import ParquetReader

    def reader(**kw: Any) -> Any:
        r = ParquetReader()
        r.open(str(path), pre_buffer=True, arrow_extensions_enabled=True, **kw)  # pq.ParquetFile's settings
        return r

    schema = reader().schema_arrow
    names = [f.name for f in schema]
    wanted = [f for f in schema if _wanted(f.name)]
    if any(_is_nested(f.type) for f in wanted):
        raise ValueError("a nested column: pq.ParquetFile maps its leaves")
    r = reader(read_dictionary=[f.name for f in wanted if _is_text(f.type)])
    return names, r.read_all(column_indices=[r.column_name_idx(f.name) for f in wanted], use_threads=True)


def _is_nested(arrow_type: Any) -> bool:
    import pyarrow as pa

    return pa.types.is_nested(arrow_type)


def _from_table(table: Any, source: str, where: Callable[[int], str]) -> _RawTable:
    """A pyarrow table's columns the evaluation reads as numpy arrays / :class:`_TextColumn`."""
    if table.num_rows == 0:
        raise InputError("no data rows", source=source)
    cols = {name: ((_text_column(c) if _is_text(c.type) else c.to_numpy()) if _wanted(name) else None)
            for name, c in zip(table.column_names, table.columns)}
    return _RawTable(cols, table.num_rows, source, where)


def read_raw(path: str | os.PathLike[str], options: ReadOptions | None = None) -> _RawTable:
    opts = options or ReadOptions()
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise InputError("no such file", source=source)
    if path.is_dir():
        raise InputError("is a directory, not a points file", source=source)
    try:
        size = path.stat().st_size
        with open(path, "rb") as fh:
            magic = fh.read(4)
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", source=source) from None
    if size == 0:
        raise InputError("file is empty", source=source)
    if magic == b"PAR1" or path.suffix.lower() in (".parquet", ".pq"):
        t = _read_parquet(path, source)
        t.read_as = {"format": "parquet"}
        return t
    try:
        text, bom = read_sample(path)
        lines = text.splitlines()
        if not lines or not lines[0].strip():
            raise InputError("file is empty (no header line)", source=source)
        dialect = sniff(lines, bom=bom, separator=opts.separator, decimal=opts.decimal, source=source)
        header = header_fields(lines[0], dialect.separator)
        check_unique(header, source)
        if size > BIG_CSV_BYTES:
            t = _read_big_csv(path, source, dialect, header)
        else:
            t = _read_small_csv(path, source, dialect)
    except UnicodeDecodeError:
        raise InputError(not_text_reason(path), source=source) from None
    t.read_as = {"format": "csv", **dialect.as_dict(), "read_as": dialect.describe()}
    return t


# ---------------------------------------------------------------- normalising


def _find(columns: Mapping[str, Any], spellings: Sequence[str]) -> str | None:
    lowered = {str(k).strip().lower(): k for k in columns}
    for s in spellings:
        if s in lowered:
            return lowered[s]
    return None


def _to_float(raw: np.ndarray, name: str, t: _RawTable, *, required: bool) -> np.ndarray:
    """Convert one column, naming the first bad cell; NaN/inf allowed only in optional columns."""
    if isinstance(raw, _TextColumn):
        raw = raw.to_numpy()
    if raw.dtype.kind in "fiub":
        values = raw.astype(np.float64, copy=False)  # a float64 column as read, not a copy (issue 16)
    else:
        if t.decimal == ",":
            raw = _comma_to_point(raw, name, t)
        try:
            values = np.asarray(raw, dtype=np.float64)
        except (ValueError, TypeError):
            values = np.empty(t.n_rows)
            for i, cell in enumerate(raw):
                text = "" if cell is None else str(cell).strip()
                if text == "" and not required:
                    values[i] = math.nan
                    continue
                try:
                    values[i] = float(text)
                except ValueError:
                    what = "empty" if text == "" else f"not a number ({text!r}{_comma_hint(text, t)})"
                    raise InputError(f"{t.where(i)}, column '{name}': {what}", source=t.source) from None
    if required:
        bad = ~np.isfinite(values)
        if bad.any():
            i = int(np.argmax(bad))
            what = "empty" if np.isnan(values[i]) and _is_blank(raw[i]) else _not_finite(float(values[i]))
            raise InputError(f"{t.where(i)}, column '{name}': {what}", source=t.source)
    return values


def _to_run(raw: Any, name: str, t: _RawTable) -> np.ndarray:
    """The run numbers as int64; a fraction is refused naming its row. An integer column
    as read is whole already (no float copy and rounding of a million runs, issue 16)."""
    if not isinstance(raw, _TextColumn) and raw.dtype.kind in "iu" and raw.dtype.itemsize <= 8 and (
            raw.dtype.kind == "i" or raw.size == 0 or int(raw.max()) < 2**63):
        return raw.astype(np.int64, copy=False)
    run_f = _to_float(raw, name, t, required=True)
    frac = run_f != np.round(run_f)
    if frac.any():
        i = int(np.argmax(frac))
        raise InputError(f"{t.where(i)}, column '{name}': run {float(run_f[i])} is not a whole number", source=t.source)
    return run_f.astype(np.int64)


def _comma_to_point(raw: np.ndarray, name: str, t: _RawTable) -> np.ndarray:
    """Decimal-comma cells as Python floats read them; a decimal point there is refused (ambiguous)."""
    text = np.asarray(["" if c is None else str(c) for c in raw], dtype=str)
    has_point = np.char.find(text, ".") >= 0
    if has_point.any():
        i = int(np.argmax(has_point))
        raise InputError(f"{t.where(i)}, column '{name}': {str(text[i])!r} has a decimal point, the file's decimal mark "
                         f"is ',' (save it with one mark, or give --decimal .)", source=t.source)
    return np.char.replace(text, ",", ".")


def _comma_hint(text: str, t: _RawTable) -> str:
    if t.decimal == "." and "," in text and text.replace(",", "", 1).lstrip("+-").isdigit():
        return "; a decimal comma? give --decimal ,"
    return ""


def _not_finite(x: float) -> str:
    return "NaN (not a number)" if math.isnan(x) else f"{x} is not a finite number"


def _is_blank(cell: Any) -> bool:
    return cell is None or (isinstance(cell, str) and cell.strip() == "")


def parse_directions(raw: np.ndarray, name: str = "direction", t: _RawTable | None = None) -> np.ndarray:
    """``up`` flags from direction words; unknown words raise naming the first bad row."""
    if isinstance(raw, _TextColumn):
        return _coded_directions(raw, name, t)
    if raw.dtype.kind in "iuf":
        values = raw.astype(np.float64)
        ok = (values == 1) | (values == -1)
        if not ok.all():
            i = int(np.argmax(~ok))
            _bad_direction(raw[i], i, name, t)
        return values > 0
    text = np.asarray(raw, dtype=object)
    none = np.array([c is None for c in text], dtype=bool) if text.dtype == object else np.zeros(len(text), bool)
    if none.any():
        _bad_direction(None, int(np.argmax(none)), name, t)
    uniq, inverse = np.unique(text.astype(str), return_inverse=True)
    mapped = np.empty(len(uniq), dtype=np.int8)
    for k, word in enumerate(uniq):
        w = word.strip().lower()
        if w in _UP_WORDS:
            mapped[k] = 1
        elif w in _DOWN_WORDS:
            mapped[k] = 0
        else:
            i = int(np.argmax(inverse == k))
            _bad_direction(word, i, name, t)
    return mapped[inverse].astype(bool)


def _coded_directions(col: _TextColumn, name: str, t: _RawTable | None) -> np.ndarray:
    """:func:`parse_directions` on codes: each distinct word is read once, the rows by a table look-up.

    Refuses what the per-row path refuses, naming the same row: the first missing cell,
    else the first row of the unknown word that sorts first.
    """
    missing = col.codes < 0
    if missing.any():
        _bad_direction(None, int(np.argmax(missing)), name, t)
    lut = np.array([1 if w in _UP_WORDS else 0 if w in _DOWN_WORDS else -1
                    for w in (word.strip().lower() for word in col.words)], dtype=np.int8)
    if (lut < 0).any():  # an unknown word: refused if a row uses it (a file's dictionary may hold unused words)
        present = np.bincount(col.codes, minlength=len(col.words)) > 0
        bad = [(word, k) for k, word in enumerate(col.words) if lut[k] < 0 and present[k]]
        if bad:
            word, k = min(bad)
            _bad_direction(word, int(np.argmax(col.codes == k)), name, t)
    return (lut == 1)[col.codes]  # one look-up per row straight into the flags (issue 16)


def _bad_direction(word: Any, i: int, name: str, t: _RawTable | None) -> None:
    where = t.where(i) if t else f"row {i + 1}"
    source = t.source if t else ""
    shown = "empty" if word is None or str(word).strip() == "" else repr(str(word))
    raise InputError(
        f"{where}, column '{name}': unknown direction {shown} (use up/down, +/-, forward/backward)", source=source
    )


def _normalise(t: _RawTable) -> Points:
    check_unique([str(c) for c in t.columns], t.source)
    names: dict[str, str] = {}
    for req in REQUIRED:
        col = _find(t.columns, (req,))
        if col is None:
            have = ", ".join(str(c) for c in t.columns)
            raise InputError(f"missing column '{req}' (columns found: {have})", source=t.source)
        names[req] = col
    dev_col = _find(t.columns, (DEVIATION,))
    act_col = _find(t.columns, (ACTUAL,))
    if dev_col is None and act_col is None:
        have = ", ".join(str(c) for c in t.columns)
        raise InputError(f"missing column 'actual_mm' or 'deviation_um' (columns found: {have})", source=t.source)

    target = _to_float(t.columns[names["target_mm"]], names["target_mm"], t, required=True)
    run = _to_run(t.columns[names["run"]], names["run"], t)
    up = parse_directions(t.columns[names["direction"]], names["direction"], t)
    if dev_col is not None:
        deviation = _to_float(t.columns[dev_col], dev_col, t, required=True)
    else:
        actual = _to_float(t.columns[act_col], act_col, t, required=True)  # type: ignore[index]
        deviation = np.subtract(actual, target)
        deviation *= 1000.0  # (actual − target) · 1000, one array instead of two

    extra: dict[str, np.ndarray] = {}
    for canonical, spellings in OPTIONAL_COLUMNS.items():
        col = _find(t.columns, spellings)
        if col is not None:
            extra[canonical] = _to_float(t.columns[col], col, t, required=False)
    pts = make_points(target, run, up, deviation, extra, source=t.source, where=t.where)
    return replace(pts, read_as=dict(t.read_as)) if t.read_as else pts


def make_points(
    target_mm: Any,
    run: Any,
    up: Any,
    deviation_um: Any,
    extra: Mapping[str, Any] | None = None,
    *,
    source: str = "",
    where: Callable[[int], str] = _row_where,
) -> Points:
    """Build :class:`Points` from arrays, rejecting duplicate (target, run, direction) rows."""
    target, uniq = _rounded_targets(np.asarray(target_mm, dtype=np.float64))
    run_a = np.asarray(run, dtype=np.int64)
    up_a = np.asarray(up, dtype=bool)
    dev = np.asarray(deviation_um, dtype=np.float64)
    n = target.shape[0]
    if n == 0:
        raise InputError("no data rows", source=source)
    if not (run_a.shape[0] == up_a.shape[0] == dev.shape[0] == n):
        raise InputError("columns differ in length", source=source)
    for name, values in (("target_mm", target), ("deviation_um", dev)):
        finite = np.isfinite(values)
        if not finite.all():
            i = int(np.argmin(finite))
            raise InputError(f"{where(i)}, column '{name}': {_not_finite(float(values[i]))}", source=source)
    ext = {k: np.asarray(v, dtype=np.float64) for k, v in (extra or {}).items()}
    pts = Points(target, run_a, up_a, dev, ext, source)
    if uniq is not None:  # the distinct targets are known already: only each row's index is left
        object.__setattr__(pts, "_groups", (target, *distinct_index(target, uniq)))
    if not _has_duplicates(pts.groups(), run_a, up_a):
        return pts
    order = np.lexsort((up_a, run_a, target))  # name the first duplicate in (target, run, direction) order
    same = (
        (np.diff(target[order]) == 0) & (np.diff(run_a[order]) == 0) & (np.diff(up_a[order].astype(np.int8)) == 0)
    )
    if same.any():
        k = int(np.argmax(same))
        a, b = sorted((int(order[k]), int(order[k + 1])))
        d = "up" if up_a[a] else "down"
        raise InputError(
            f"{where(b)}: duplicates {where(a)} (target {_fmt_mm(target[a])} mm, run {run_a[a]}, {d})", source=source
        )
    return pts


def _rounded_targets(raw: np.ndarray) -> tuple[np.ndarray, np.ndarray | None]:
    """``np.round(raw, TARGET_DECIMALS)`` and, when the column was rounded already (a test's
    targets), the same array and its distinct values, without a rounded copy of every row."""
    uniq = sorted_distinct(raw)
    if np.isfinite(uniq).all() and np.array_equal(np.round(uniq, TARGET_DECIMALS), uniq):
        return raw, uniq  # every row is one of these, and rounding leaves each as it is (bit for bit: ±0 keep their sign)
    return np.round(raw, TARGET_DECIMALS), None


def _has_duplicates(groups: tuple[np.ndarray, np.ndarray], run: np.ndarray, up: np.ndarray) -> bool:
    """Whether two rows share (target, run, direction): a count (or one sort) of an integer
    key, not a three-key lexsort (a million rows: a third of the time)."""
    targets, ti = groups
    r0, span = int(run.min()), int(run.max()) - int(run.min()) + 1
    cells = 2 * targets.size * span  # distinct (target, run, direction) keys possible
    if cells > 2**62:
        return True  # no integer key: let the lexsort decide
    key = ti * span  # (ti · span + run − r0) · 2 + up, in place: one array of a million, not four
    key += run
    key -= r0
    key *= 2
    key += up
    if cells <= 8 * key.size + 1024:  # a flag per possible key (1 byte), not a count (8)
        seen = np.zeros(cells, dtype=bool)
        seen[key] = True
        return int(np.count_nonzero(seen)) != key.size
    key.sort()
    return bool((key[1:] == key[:-1]).any())


def _fmt_mm(x: float) -> str:
    return f"{x:.6f}".rstrip("0").rstrip(".")


# ---------------------------------------------------------------- entry points


def load_points(path: str | os.PathLike[str], options: ReadOptions | None = None) -> Points:
    """Read and validate a points table from a CSV or Parquet file, refusing the implausible."""
    from .angles import apply_beam_sign
    from .plausible import check_points

    opts = options or ReadOptions()
    t = read_raw(path, opts)
    pts = _normalise(t)
    check_points(apply_beam_sign(pts, opts.beam_sign, opts.datum_mm), max_deviation_um=opts.max_deviation_um,
                 where=t.where, from_actual=_find(t.columns, (DEVIATION,)) is None)
    return pts


def as_points(data: Any, *, source: str = "") -> Points:
    """Points from a :class:`Points`, a path, a polars/pandas DataFrame, a pyarrow Table,
    a mapping of column name → sequence, or a sequence of row mappings."""
    if isinstance(data, Points):
        return data
    if isinstance(data, (str, os.PathLike)):
        return load_points(data)
    if hasattr(data, "column_names") and hasattr(data, "num_rows"):  # pyarrow.Table
        cols = {n: data.column(n).to_numpy() for n in data.column_names}
        return _normalise(_RawTable(_nonempty(cols, source), data.num_rows, source, _row_where))
    if hasattr(data, "columns") and hasattr(data, "__getitem__") and not isinstance(data, Mapping):
        cols = {str(n): np.asarray(data[n]) for n in data.columns}  # polars / pandas
        n = len(next(iter(cols.values()))) if cols else 0
        return _normalise(_RawTable(_nonempty(cols, source, n), n, source, _row_where))
    if isinstance(data, Mapping):
        cols = {str(k): np.asarray(v) for k, v in data.items()}
        n = len(next(iter(cols.values()))) if cols else 0
        return _normalise(_RawTable(_nonempty(cols, source, n), n, source, _row_where))
    if isinstance(data, Sequence):
        rows = list(data)
        if not rows:
            raise InputError("no data rows", source=source)
        keys = list(rows[0].keys())
        cols = {k: np.asarray([r.get(k) for r in rows]) for k in keys}
        return _normalise(_RawTable(cols, len(rows), source, _row_where))
    raise TypeError(f"cannot make a points table from {type(data).__name__}")


def _nonempty(cols: dict[str, np.ndarray], source: str, n: int | None = None) -> dict[str, np.ndarray]:
    if not cols or (n is not None and n == 0) or any(len(v) == 0 for v in cols.values()):
        raise InputError("no data rows", source=source)
    return cols
