"""The run journal: every captured point on disk, flushed and fsynced, before it is published.

One fsync per point (issue 16): the points stream is the durable record, fsynced on every
append; the raw-sample and environment rows of a point are written and flushed before it
(so a process crash loses nothing), and fsynced by :meth:`RunJournal.sync_rows` off the
critical path (the runner asks at most once a second) and when the journal closes. A
power failure can thus lose only raw rows of the last second, never a published point;
:func:`journal_notes` names the points whose raw samples are missing.

Parquet has no footer until closed, so a run is journalled as Arrow IPC *streams*, which
a reader can read batch by batch up to the last complete one — a SIGKILL mid-run loses
nothing that was captured. The files of a run directory are :mod:`.layout`'s; the columns
are :mod:`axiscal.schemas.tables`' (the same as the Parquet store's, mapped by
:mod:`.tables`), so polars/pyarrow read the journal directly. The ``doc`` column of the
points is the MessagePack CapturedPoint, the replay's source of truth.
"""

from __future__ import annotations

import os
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import msgspec
import pyarrow as pa

from axiscal.schemas import CapturedPoint, CaptureSamples, EnvReading, RunStart, RunStop, SampleReplay, decode, encode_json
from axiscal.schemas.tables import TABLES

from .damage import DamagedState, first_line
from .layout import META_RUN_ID, META_START, START, STOP, SEGMENT_KINDS, UnsafeRunPath, list_runs, next_segment, run_dir, run_dirs, runs_root, segment_name, segments
from .tables import arrow_schema, env_columns, env_readings, point_columns, sample_columns, windows_of

#: run_dir & co. are :mod:`.layout`'s, named here too because the journal's users have always found them here
__all__ = ["START", "STOP", "OldRun", "RunJournal", "SegmentScan", "UnsafeRunPath", "check_runs", "iter_batches", "journal_notes",
           "list_runs", "missing_samples", "next_segment", "read_env", "read_points", "read_samples", "read_start", "read_stop", "read_table", "sample_replay",
           "run_dir", "run_dirs", "runs_root", "scan_segment", "segments", "windows_of", "write_stop"]


def _schema(kind: str, start: RunStart) -> pa.Schema:
    return arrow_schema(TABLES[kind], metadata={META_RUN_ID: start.run_id, META_START: encode_json(start)})


def _fsync_write(path: Path, data: bytes) -> None:
    """Write atomically: temp file, fsync, rename, fsync the directory."""
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


#: the end-of-stream marker of an Arrow IPC stream (continuation 0xFFFFFFFF, length 0)
_EOS = b"\xff\xff\xff\xff\x00\x00\x00\x00"


class _Stream:
    """One IPC stream segment; every write is flushed (in the OS before it returns), :meth:`sync` fsyncs.

    The stream is written message by message, as the Arrow IPC streaming format lays it out
    (https://arrow.apache.org/docs/format/Columnar.html#ipc-streaming-format: the schema
    message, record-batch messages, the end-of-stream marker), from pyarrow's own
    ``Schema.serialize`` / ``RecordBatch.serialize`` — the bytes ``pa.ipc.new_stream``
    writes, one ``write`` per batch (tests/daemon/test_journal.py compares them). A
    batch is built from its rows as one struct array (one conversion instead of one
    per column: ~50 instead of ~160 µs for a point's 31 columns; issue 16 goal 1). The
    schema goes out at creation, so a reader of a fresh segment sees an empty table.
    """

    def __init__(self, path: Path, schema: pa.Schema):
        self.path = path
        self.schema = schema
        self._names = schema.names
        self._type = pa.struct(list(schema))
        self._file = open(path, "wb")
        self._file.write(schema.serialize())
        self.dirty = True
        self._sync()
        _fsync_dir(path.parent)

    def write(self, columns: dict) -> None:
        self._file.write(self.batch(columns).serialize())
        self._file.flush()
        self.dirty = True

    def batch(self, columns: dict) -> pa.RecordBatch:
        """``columns`` (name → list, every column of the schema in its order) as one record batch."""
        if list(columns) != self._names:  # a struct conversion would fill a missing column with nulls
            raise ValueError(f"{self.path.name}: columns {list(columns)} are not the stream's {self._names}")
        rows = [dict(zip(self._names, r)) for r in zip(*columns.values())]
        return pa.RecordBatch.from_struct_array(pa.array(rows, type=self._type))

    def sync(self) -> None:
        """fsync what was written since the last sync (no-op when nothing was)."""
        if self.dirty:
            self._sync()

    def _sync(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())
        self.dirty = False

    def close(self) -> None:
        try:
            self._file.write(_EOS)
            self._sync()
        finally:
            self._file.close()


class RunJournal:
    """Writer for one run. Thread-safe (the runner writes from a worker thread)."""

    def __init__(self, directory: Path, start: RunStart, segment: int, origin: RunStart | None = None):
        self.dir = directory
        self.start = start
        #: the run's first start document: its ``time`` is the zero of every segment's ``time_s``
        self.origin = origin or start
        self.segment = segment
        self._lock = threading.Lock()
        self._points, self._samples, self._env = (
            _Stream(directory / segment_name(kind, segment), _schema(kind, start)) for kind in SEGMENT_KINDS)
        self.closed = False

    @classmethod
    def create(cls, data_dir: str | os.PathLike, start: RunStart) -> "RunJournal":
        d = run_dir(data_dir, start.run_id, start.cell)
        d.mkdir(parents=True, exist_ok=False)
        _fsync_dir(d.parent)
        _fsync_write(d / START, encode_json(start))
        return cls(d, start, 0)

    @classmethod
    def reopen(cls, data_dir: str | os.PathLike, run_id: str, start: RunStart | None = None) -> "RunJournal":
        """Continue a run after an interruption: new segments after the existing ones.

        ``start`` is the resumed session's run-start document (``resumed=True``); it is
        kept as ``start-<k>.json`` beside the original ``start.json``. stop.json goes.
        """
        d = run_dir(data_dir, run_id)
        original = read_start(d)
        if original is None:
            raise FileNotFoundError(f"run {run_id} has no journal at {d}")
        if original.version < 2:
            raise OldRun(f"run {run_id} was journalled by schema version {original.version} (its points are "
                         f"material-corrected at capture); this daemon cannot continue it: start a new run")
        (d / STOP).unlink(missing_ok=True)
        segment = next_segment(d)
        if start is not None:
            _fsync_write(d / f"start-{segment}.json", encode_json(start))
        return cls(d, start or original, segment, origin=original)

    def append_point(self, point: CapturedPoint) -> None:
        """Write the point and fsync the points stream: durable when this returns (one fsync)."""
        cols = point_columns(self.origin, [point])
        with self._lock:
            self._points.write(cols)
            self._points.sync()

    def append_samples(self, seq: int, attempt: int, t: list[float], ch1: list[float], ch2: list[float], ch3: list[float],
                       status: list[int]) -> None:
        """Write (and flush) a capture window's raw samples; fsynced by :meth:`sync_rows` or :meth:`close`."""
        cols = sample_columns([CaptureSamples(seq=seq, attempt=attempt, t=t, ch1_mm=ch1, ch2_mm=ch2, ch3_mm=ch3, status=status)])
        with self._lock:
            self._samples.write(cols)

    def append_env(self, env: EnvReading, seq: int | None = None) -> None:
        """Write (and flush) an environment row; fsynced by :meth:`sync_rows` or :meth:`close`."""
        cols = env_columns(self.origin, [env], [seq])
        with self._lock:
            if self.closed:
                return
            self._env.write(cols)

    def sync_rows(self) -> None:
        """fsync the raw-sample and environment streams (what :meth:`append_point` leaves to later)."""
        with self._lock:
            if self.closed:
                return
            self._samples.sync()
            self._env.sync()

    def finish(self, stop: RunStop, seal=None) -> RunStop:
        """Close the streams, seal the stop from what is on disk (``seal(dir, stop)``), write it."""
        self.close()
        if seal is not None:
            stop = seal(self.dir, stop)
        write_stop(self.dir, stop)
        return stop

    def close(self) -> None:
        with self._lock:
            if self.closed:
                return
            self.closed = True
            for s in (self._points, self._samples, self._env):
                try:
                    s.close()
                except Exception:  # noqa: BLE001 - closing a broken file must not hide the cause
                    pass


class OldRun(ValueError):
    """A run journalled under another schema version, which this daemon cannot continue."""


# ---- reading -----------------------------------------------------------------------


@dataclass
class SegmentScan:
    """What could be read of one segment: complete batches and rows, and the bytes after them."""

    path: Path
    batches: int = 0
    rows: int = 0
    size: int = 0
    good_bytes: int = 0  # offset just after the last complete batch (or the schema)
    error: str = ""

    @property
    def torn(self) -> bool:
        return self.good_bytes < self.size

    def note(self) -> str:
        return (f"{self.path.name}: {self.rows} row(s) in {self.batches} complete batch(es) recovered, "
                f"{self.size - self.good_bytes} byte(s) after them unreadable ({self.error or 'truncated'})")


_RESTORE = "restore it from a backup or move the run directory out of the data dir, then start again"


def _read_bytes(path: Path) -> bytes | None:
    try:
        return path.read_bytes()
    except FileNotFoundError:
        return None
    except OSError as exc:
        raise DamagedState(path, f"cannot be read ({exc.strerror or first_line(exc)})", _RESTORE) from None


def scan_segment(path: Path) -> tuple[list[pa.RecordBatch], SegmentScan]:
    """Every complete batch of a segment and how far it could be read.

    A SIGKILL mid-write leaves a torn last batch: reading stops there and the batches
    before it are kept. Past the last complete batch, a torn write and damaged bytes look
    alike (an IPC stream cannot be resynchronised), so both count as unreadable bytes.
    A file that cannot be read at all (permissions, I/O error) is :class:`DamagedState`.
    """
    data = _read_bytes(path)
    scan = SegmentScan(path)
    if data is None:
        return [], scan
    scan.size = len(data)
    batches: list[pa.RecordBatch] = []
    buf = pa.BufferReader(data)
    try:
        reader = pa.ipc.open_stream(buf)
    except (OSError, pa.ArrowInvalid) as exc:
        scan.error = f"no readable schema: {first_line(exc)}" if data else ""
        return batches, scan
    scan.good_bytes = buf.tell()
    while True:
        try:
            batch = reader.read_next_batch()
        except StopIteration:
            scan.good_bytes = scan.size if not scan.error else scan.good_bytes
            return batches, scan
        except (OSError, pa.ArrowInvalid) as exc:
            scan.error = first_line(exc)
            return batches, scan
        batches.append(batch)
        scan.batches += 1
        scan.rows += batch.num_rows
        scan.good_bytes = buf.tell()


def iter_batches(path: Path) -> Iterator[pa.RecordBatch]:
    """Every complete batch of a segment; a torn tail (SIGKILL mid-write) ends the stream."""
    yield from scan_segment(path)[0]


def _read_doc(d: Path, name: str, typ):
    data = _read_bytes(d / name)
    if data is None:
        return None
    try:
        return decode(data, typ, "json")
    except ValueError as exc:
        raise DamagedState(d / name, f"not a readable {typ.__name__} document ({first_line(exc)})", _RESTORE) from None


def read_start(d: Path) -> RunStart | None:
    """The run-start document; None when there is none, :class:`DamagedState` when it is unreadable."""
    return _read_doc(d, START, RunStart)


def read_stop(d: Path) -> RunStop | None:
    """The run-stop document; None while running or after a crash, :class:`DamagedState` when unreadable."""
    return _read_doc(d, STOP, RunStop)


def write_stop(d: Path, stop: RunStop) -> None:
    """Write (or write again, once the disk has room) a run's stop document."""
    _fsync_write(d / STOP, encode_json(stop))


def read_points(d: Path) -> list[CapturedPoint]:
    """Every journalled point, in seq order, one per seq (a re-captured seq keeps the last)."""
    by_seq: dict[int, CapturedPoint] = {}
    dec = msgspec.msgpack.Decoder(CapturedPoint)
    for seg in segments(d, "points"):
        for batch in iter_batches(seg):
            for doc in batch.column("doc").to_pylist():
                p = dec.decode(doc)
                by_seq[p.seq] = p
    return [by_seq[k] for k in sorted(by_seq)]


def read_table(d: Path, kind: str) -> pa.Table | None:
    """All segments of ``points`` / ``samples`` / ``env`` as one table (None when empty)."""
    batches = [b for seg in segments(d, kind) for b in iter_batches(seg)]
    if not batches:
        return None
    return pa.Table.from_batches(batches).replace_schema_metadata(None)


def read_samples(d: Path) -> list[CaptureSamples]:
    """Every journalled capture window, grouped by :func:`.tables.windows_of`."""
    table = read_table(d, "samples")
    return windows_of(table.to_pydict()) if table is not None else []


def sample_replay(run_id: str, d: Path) -> SampleReplay:
    """The journal's samples and environment readings: the daemon's ``runs/<run>/samples``
    reply, what its seal digests (daemon.signing) and what ``axiscal verify`` re-checks."""
    return SampleReplay(run_id=run_id, windows=read_samples(d), env=read_env(d))


def read_env(d: Path) -> list[EnvReading]:
    """Every journalled environment reading, segment by segment (a version-1 segment has other columns)."""
    return [e for seg in segments(d, "env") for b in iter_batches(seg) for e in env_readings(b.to_pylist())]


def journal_notes(d: Path) -> list[str]:
    """One note per torn segment of a run (what was recovered, how much was not), and one
    naming the journalled points whose raw samples are not on disk (see the module doc)."""
    notes = []
    for kind in ("points", "samples", "env"):
        for seg in segments(d, kind):
            scan = scan_segment(seg)[1]
            if scan.torn:
                notes.append(scan.note())
    missing = missing_samples(d)
    if missing:
        shown = ", ".join(str(k) for k in missing[:10]) + (", …" if len(missing) > 10 else "")
        notes.append(f"raw samples of {len(missing)} journalled point(s) not on disk (seq {shown}): written after the "
                     f"last sync before a power failure; the points themselves are durable")
    return notes


def missing_samples(d: Path) -> list[int]:
    """Seqs of journalled points that have no raw-sample window in the journal."""
    points = read_table(d, "points")
    if points is None:
        return []
    samples = read_table(d, "samples")
    have = set(samples.column("seq").to_pylist()) if samples is not None else set()
    return sorted(set(points.column("seq").to_pylist()) - have)


def check_runs(data_dir: str | os.PathLike) -> dict[str, list[str]]:
    """Check every run's documents at start-up; return the torn-journal notes of unfinished runs.

    A run document (``start*.json``, ``stop.json``) that cannot be read, or segments
    without a ``start.json``, is :class:`DamagedState`: the daemon cannot list, replay or
    resume that run, and must not quietly drop it.
    """
    out: dict[str, list[str]] = {}
    for d in run_dirs(data_dir):
        start = read_start(d)
        if start is None:
            raise DamagedState(d / START, "missing beside the run's journal", _RESTORE)
        for extra in sorted(d.glob("start-*.json")):
            _read_doc(d, extra.name, RunStart)
        if read_stop(d) is None:
            notes = journal_notes(d)
            if notes:
                out[d.name] = notes
    return out
