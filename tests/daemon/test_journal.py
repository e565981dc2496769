"""The journal keeps every point that was written, even when the writer dies mid-write."""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys
import tempfile
import textwrap

import msgspec
import pyarrow as pa

from axiscal.store import journal as jr
from axiscal.schemas import CapturedPoint, ChannelStats, EnvReading, RunStart, RunStop, TestProgram


def _start(run_id: str = "r1") -> RunStart:
    return RunStart(
        run_id=run_id, job_id="j1", cell="cell1", time=1.0, program=TestProgram(), targets_mm=[10.0, 20.0],
        plan=[], soft_limits_mm=(0.0, 200.0), datum_mm=10.0, devices=[], software_version="t",
    )


def _point(seq: int) -> CapturedPoint:
    env = EnvReading(time=seq, air_temp_c=[20.0, 20.1], pressure_pa=101325.0, humidity_pct=40.0, wavelength_nm=632.99)
    ch = [ChannelStats(mean_mm=seq + c / 10, std_um=0.1, min_mm=seq, max_mm=seq + 1, n=10) for c in range(3)]
    return CapturedPoint(
        seq=seq, target_index=seq % 2, target_mm=10.0 * seq, run=1, direction="up" if seq % 2 else "down",
        actual_mm=10.0 * seq + 0.001, deviation_um=1.0 + seq, channels=ch, feedback_mm=10.0 * seq, env=env,
        t_move_start=0.0, t_in_position=1.0, t_capture=2.0, pitch_urad=None if seq else 1.5,
    )


def test_points_round_trip_through_the_journal_with_flat_columns(tmp_path):
    j = jr.RunJournal.create(tmp_path, _start())
    pts = [_point(i) for i in range(5)]
    for p in pts:
        j.append_point(p)
    j.append_samples(0, 0, [0.0, 0.1], [1.0, 1.1], [2.0, 2.1], [3.0, 3.1], [0, 1])
    j.append_env(pts[0].env, seq=0)
    j.finish(RunStop(run_id="r1", time=3.0, status="ok", points=5))
    d = jr.run_dir(tmp_path, "r1")
    assert d == tmp_path / "runs" / "r1"
    assert jr.read_points(d) == pts
    assert jr.read_start(d) == _start()
    assert jr.read_stop(d).status == "ok"
    table = jr.read_table(d, "points")
    assert table.column("deviation_um").to_pylist() == [p.deviation_um for p in pts]
    assert table.column("direction").to_pylist() == [p.direction for p in pts]
    samples = jr.read_table(d, "samples")
    assert samples.column("ch2_mm").to_pylist() == [2.0, 2.1] and samples.column("status").to_pylist() == [0, 1]
    assert jr.read_env(d) == [pts[0].env]
    # the run-start document travels in the stream's schema metadata too
    meta = pa.ipc.open_stream(pa.BufferReader((d / "points-0.arrows").read_bytes())).schema.metadata
    assert b"axiscal.run_start" in meta and b'"run_id":"r1"' in meta[b"axiscal.run_start"]


def test_a_torn_tail_loses_only_the_unfinished_batch(tmp_path):
    j = jr.RunJournal.create(tmp_path, _start())
    for i in range(3):
        j.append_point(_point(i))
    seg = jr.run_dir(tmp_path, "r1") / "points-0.arrows"
    size = seg.stat().st_size
    j.append_point(_point(3))
    data = seg.read_bytes()
    seg.write_bytes(data[: size + (len(data) - size) // 2])  # half of the fourth batch
    assert [p.seq for p in jr.read_points(seg.parent)] == [0, 1, 2]


def test_resumed_run_appends_a_segment_and_readers_chain_them(tmp_path):
    j = jr.RunJournal.create(tmp_path, _start())
    j.append_point(_point(0))
    j.append_point(_point(1))
    j.close()
    j2 = jr.RunJournal.reopen(tmp_path, "r1")
    assert j2.segment == 1
    j2.append_point(_point(1))  # recaptured after the crash: the later one wins
    j2.append_point(_point(2))
    j2.close()
    d = jr.run_dir(tmp_path, "r1")
    assert [p.seq for p in jr.read_points(d)] == [0, 1, 2]
    assert jr.list_runs(tmp_path) == ["r1"]


def test_points_survive_sigkill_of_the_writer(tmp_path):
    """A writer process killed without any chance to close: everything appended is readable."""
    code = textwrap.dedent(
        f"""
        import os, signal
        from tests.daemon.test_journal import _start, _point
        from axiscal.store import journal as jr
        j = jr.RunJournal.create({str(tmp_path)!r}, _start())
        for i in range(7):
            j.append_point(_point(i))
        os.kill(os.getpid(), signal.SIGKILL)
        """
    )
    # run from the repository root: ``tests`` is a package there (pyproject: pythonpath ".")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60, cwd=Path(__file__).parents[2])
    assert proc.returncode == -9, proc.stderr.decode()
    d = jr.run_dir(tmp_path, "r1")
    assert [p.seq for p in jr.read_points(d)] == list(range(7))
    assert jr.read_stop(d) is None


def test_points_whose_raw_samples_never_reached_the_disk_are_named(tmp_path):
    """Only the points stream is fsynced before a publish (issue 16): after a power failure the
    raw samples of the last points may be missing; the notes say which, nothing is silent."""
    j = jr.RunJournal.create(tmp_path, _start())
    for i in range(3):
        if i != 1:
            j.append_samples(i, 0, [0.0], [1.0], [2.0], [3.0], [0])
        j.append_point(_point(i))
    j.close()
    d = jr.run_dir(tmp_path, "r1")
    assert jr.missing_samples(d) == [1]
    (note,) = jr.journal_notes(d)
    assert "raw samples of 1 journalled point(s) not on disk (seq 1)" in note


# ---- the stream's bytes (issue 16 goal 1: a batch per point without pyarrow's per-column conversion) ----

from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from axiscal.store.tables import env_columns, point_columns, sample_columns  # noqa: E402
from axiscal.schemas import CaptureSamples  # noqa: E402

_floats = st.one_of(st.none(), st.floats(allow_nan=True, allow_infinity=True), st.just(-0.0))


def _writer_bytes(schema: pa.Schema, batches: list[dict]) -> bytes:
    """What pyarrow's own stream writer makes of the same columns (from_pydict, write_batch, close)."""
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, schema) as w:
        for cols in batches:
            w.write_batch(pa.RecordBatch.from_pydict(cols, schema=schema))
    return sink.getvalue().to_pybytes()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seq=st.integers(0, 2**40), pitch=_floats, yaw=_floats, temps=st.lists(_floats, max_size=4),
       pressure=_floats, n=st.integers(0, 12), values=st.lists(_floats, min_size=12, max_size=12),
       statuses=st.lists(st.integers(0, 2**31 - 1), min_size=12, max_size=12))
def test_journal_segments_are_the_bytes_pyarrows_stream_writer_writes(tmp_path, seq, pitch, yaw, temps, pressure, n, values, statuses):
    """Every segment — points, samples, env — byte for byte what ``pa.ipc.new_stream`` writes for the
    same columns: nulls, NaN, ±inf, −0.0, empty and missing sensor lists, zero-row windows."""
    start = _start(f"r{seq}")
    d = Path(tempfile.mkdtemp(dir=tmp_path))
    j = jr.RunJournal.create(d, start)
    env = EnvReading(time=1.0, air_temp_c=[t if t is not None else float("nan") for t in temps],
                     pressure_pa=pressure if pressure is not None else float("nan"), humidity_pct=None, wavelength_nm=None,
                     material_temp_c=[20.0] if n % 2 else [])
    p = msgspec.structs.replace(_point(seq % 1000), seq=seq, pitch_urad=pitch, yaw_urad=yaw, env=env)
    win = [v if v is not None else float("nan") for v in values[:n]]
    j.append_point(p)
    j.append_samples(seq, 1, win, win, win, win, statuses[:n])
    j.append_env(env, seq=None)
    j.append_env(env, seq=seq)
    j.append_point(p)
    j.close()
    rd = jr.run_dir(d, start.run_id)
    schema = {kind: pa.ipc.open_stream(pa.BufferReader((rd / f"{kind}-0.arrows").read_bytes())).schema for kind in ("points", "samples", "env")}
    pts = point_columns(start, [p])
    smp = sample_columns([CaptureSamples(seq=seq, attempt=1, t=win, ch1_mm=win, ch2_mm=win, ch3_mm=win, status=statuses[:n])])
    assert (rd / "points-0.arrows").read_bytes() == _writer_bytes(schema["points"], [pts, pts])
    assert (rd / "samples-0.arrows").read_bytes() == _writer_bytes(schema["samples"], [smp])
    assert (rd / "env-0.arrows").read_bytes() == _writer_bytes(schema["env"], [env_columns(start, [env], [None]), env_columns(start, [env], [seq])])


def test_a_fresh_segment_is_a_readable_empty_stream_and_a_batch_is_one_write(tmp_path, monkeypatch):
    """The schema is on disk when the journal is created (a reader of a run that has no point
    yet sees its columns, not an unreadable file); a point reaches the OS in one write."""
    j = jr.RunJournal.create(tmp_path, _start())
    d = jr.run_dir(tmp_path, "r1")
    batches, scan = jr.scan_segment(d / "points-0.arrows")
    assert batches == [] and scan.size > 0 and not scan.torn and not scan.error
    writes = []
    f = j._points._file
    real = f.write
    monkeypatch.setattr(f, "write", lambda b: writes.append(len(b)) or real(b), raising=False)
    j.append_point(_point(0))
    assert len(writes) == 1
    j.close()
    assert jr.read_points(d) == [_point(0)]


def test_a_column_the_stream_does_not_have_is_refused(tmp_path):
    """As pyarrow's from_pydict refused it (KeyError): a row conversion must not fill it with nulls."""
    j = jr.RunJournal.create(tmp_path, _start())
    cols = point_columns(_start(), [_point(0)])
    cols.pop("doc")
    try:
        j._points.write(cols)
    except (ValueError, KeyError) as exc:
        assert "doc" in str(exc)
    else:  # a struct conversion would have written a null doc: a point the replay cannot decode
        raise AssertionError("a batch without its doc column was written")
