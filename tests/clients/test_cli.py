"""The client commands as a user runs them: ``axiscal …`` subprocesses against a cell of
``axiscal daemon`` and ``axiscal worker`` subprocesses on a free loopback port."""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time
from pathlib import Path

import pytest
from axiscal.store.journal import run_dir

from tests.support.cli import axiscal as run_axiscal, wait_connected
from tests.support.net import EXAMPLES, axiscal_cmd, free_port as _free_port

SLOW_JOB = """
kind = "iso230-2"
[program]
runs = 5
sequence = "pendulum"
[program.targets]
kind = "range"
first_mm = 10.0
last_mm = 163.0
count = 10
[program.capture]
kind = "dwell"
settle_s = 0.1
dwell_s = 200.0
samples = 5
"""


def axiscal(*args: str, endpoint: str | None = None, timeout: float = 120.0, process: bool = False) -> subprocess.CompletedProcess:
    """In this process unless ``process`` (tests.support.cli)."""
    extra = ["--connect", endpoint] if endpoint else []
    return run_axiscal(*args, *extra, timeout=timeout, process=process)


@pytest.fixture(scope="module")
def running(running_cell_processes):
    return running_cell_processes


@pytest.fixture
def slow_job(tmp_path) -> Path:
    p = tmp_path / "slow.toml"
    p.write_text(SLOW_JOB)
    return p


def _status(job_id: str, endpoint: str) -> dict:
    r = axiscal("status", job_id, "--json", endpoint=endpoint)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def _until(job_id: str, endpoint: str, state: str, timeout: float = 30.0) -> dict:
    deadline = time.monotonic() + timeout
    while (info := _status(job_id, endpoint))["state"] != state:
        assert info["state"] not in ("done", "failed", "cancelled"), f"job ended {info['state']} before {state}"
        assert time.monotonic() < deadline, f"job is {info['state']}, not {state}"
        time.sleep(0.1)
    return info


def _one_line_error(r: subprocess.CompletedProcess) -> str:
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    return lines[0]


# ---- no daemon / bad input ---------------------------------------------------------------
@pytest.mark.parametrize("args", [["status"], ["jobs"], ["submit", str(EXAMPLES / "linear-quick.toml"), "--wait"],
                                  ["watch", "--for", "1"], ["results", "r1"], ["cancel", "j1"]], ids=lambda a: a[0])
def test_no_daemon_is_one_line_and_status_3(args):
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    r = axiscal(*args, "--timeout", "2", endpoint=endpoint, timeout=20, process=args[0] == "status")  # one: the script
    assert r.returncode == 3
    line = _one_line_error(r)
    assert "no axiscal daemon" in line and endpoint in line
    assert r.stdout == ""


def test_bad_job_files_are_status_2_before_connecting(tmp_path):
    endpoint = f"tcp/127.0.0.1:{_free_port()}"  # nothing there: the file is checked first
    r = axiscal("submit", str(tmp_path / "missing.toml"), endpoint=endpoint)
    assert r.returncode == 2 and "no such job file" in _one_line_error(r)
    bad = tmp_path / "bad.toml"
    bad.write_text('kind = "iso230-2"\n[program]\nruns = "five"\n')
    r = axiscal("submit", str(bad), endpoint=endpoint)
    assert r.returncode == 2 and "job.program.runs" in _one_line_error(r)


@pytest.mark.parametrize("body, field, bound", [
    ('[program.capture]\nkind = "dwell"\nsettle_s = inf\n', "job.program.capture.settle_s", "<= 3600"),
    ('[program.capture]\nkind = "dwell"\nsamples = 1000000000\n', "job.program.capture.samples", "<= 100000"),
    ('[program.report]\nnotes = "' + "n" * 20000 + '"\n', "job.program.report.notes", "length <= 16384"),
])
def test_a_field_out_of_its_bound_is_one_line_and_status_2(tmp_path, body, field, bound):
    """Issue 12 item 4: the field and the bound, exit 2, before connecting."""
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    f = tmp_path / "job.toml"
    f.write_text('kind = "iso230-2"\n' + body)
    r = axiscal("submit", str(f), endpoint=endpoint)
    line = _one_line_error(r)
    assert r.returncode == 2 and field in line and bound in line, line


def test_a_bad_idempotency_key_is_status_2_before_connecting():
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    r = axiscal("submit", str(EXAMPLES / "move.toml"), "--idempotency-key", "k" * 200, endpoint=endpoint)
    assert r.returncode == 2 and "idempotency_key" in _one_line_error(r)


def test_submit_twice_with_one_idempotency_key_is_one_job(running):
    """Issue 12 item 5: the retry prints the first job id and says so."""
    first = axiscal("submit", str(EXAMPLES / "move.toml"), "--idempotency-key", "cli-retry-7", endpoint=running.endpoint)
    again = axiscal("submit", str(EXAMPLES / "move.toml"), "--idempotency-key", "cli-retry-7", endpoint=running.endpoint)
    assert first.returncode == 0 and again.returncode == 0, again.stderr
    assert first.stdout.strip() == again.stdout.strip() and "already accepted" in again.stderr
    test = axiscal("submit", str(EXAMPLES / "seed-pendulum-10x5.toml"), endpoint=running.endpoint)
    assert test.returncode == 0 and "of axis time" in test.stderr  # the daemon's estimate, stated on acceptance
    axiscal("cancel", test.stdout.strip(), endpoint=running.endpoint)


# ---- against a running cell ------------------------------------------------------------------
def test_submit_wait_json_prints_the_metrics_of_results_json(running):
    ep = running.endpoint
    r = axiscal("submit", str(EXAMPLES / "seed-pendulum-10x5.toml"), "--wait", "--json", "--progress-every", "0", endpoint=ep)
    assert r.returncode == 0, r.stderr
    summary = json.loads(r.stdout)  # exactly one JSON document on stdout
    # stderr is a pipe, as for the VBScript MMI and systemd: one log line per captured point (issue 15 item 5)
    points = [line for line in r.stderr.splitlines() if re.search(r"  point \d+/100  target [\d.]+ mm  run \d (up|down)  "
                                                                   r"deviation [+-][\d.]+ µm  ETA ", line)]
    assert [int(re.search(r"point (\d+)/", line).group(1)) for line in points] == list(range(1, 101)), r.stderr
    assert re.match(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d  job j", points[0])  # wall-clock stamped, for a log
    run_id = summary["run_id"]
    stored = json.loads((run_dir(running.data_dir, run_id) / "results.json").read_text())
    assert summary["metrics"] == stored["axis_parameters"]
    analyze = axiscal("analyze", str(EXAMPLES / "points-10x5.csv"), "--json")
    assert analyze.returncode == 0, analyze.stderr
    assert set(summary["metrics"]) == set(json.loads(analyze.stdout)["metrics"])
    assert summary["status"] == "ok" and "report.pdf" in summary["artefacts"]

    again = axiscal("results", run_id, "--json", endpoint=ep)
    assert again.returncode == 0 and json.loads(again.stdout) == summary
    text = axiscal("results", run_id, endpoint=ep)
    assert text.returncode == 0 and run_id in text.stdout and f"{summary['metrics']['E']:.3f}" in text.stdout
    # VDI 3441 by name and the conformance statement, as results.json has them
    assert summary["conformance"] == stored["conformance"] and summary["conformance"]["iso230_2"]["conforms"]
    assert f"{summary['vdi3441']['U']:.3f}" in text.stdout and "Maximum reversal span U" in text.stdout
    assert "follows the procedure" in text.stdout

    pdf = running.tmp_path / "report.pdf"
    got = axiscal("fetch", run_id, "report.pdf", "--out", str(pdf), endpoint=ep)
    assert got.returncode == 0, got.stderr
    assert pdf.read_bytes() == (run_dir(running.data_dir, run_id) / "report.pdf").read_bytes()
    assert pdf.read_bytes()[:5] == b"%PDF-" and "application/pdf" in got.stderr
    dcc = running.tmp_path / "certificate.dcc.xml"  # the Digital Calibration Certificate beside it (issue 14)
    got = axiscal("fetch", run_id, "certificate.dcc.xml", "--out", str(dcc), endpoint=ep)
    assert got.returncode == 0, got.stderr
    assert dcc.read_bytes() == (run_dir(running.data_dir, run_id) / "certificate.dcc.xml").read_bytes()
    assert b"<dcc:digitalCalibrationCertificate" in dcc.read_bytes() and "application/xml" in got.stderr
    missing = axiscal("fetch", run_id, "nothing.bin", "--out", str(running.tmp_path / "x"), endpoint=ep)
    assert missing.returncode == 2 and "nothing.bin" in _one_line_error(missing)
    assert not (running.tmp_path / "x").exists()


def test_a_job_the_daemon_rejects_is_status_2_with_the_field(running, tmp_path):
    f = tmp_path / "far.toml"
    f.write_text('kind = "iso230-2"\n[program]\nruns = 2\n[program.targets]\nkind = "list"\npositions_mm = [20.0, 250.0]\n')
    r = axiscal("submit", str(f), "--wait", endpoint=running.endpoint)
    assert r.returncode == 2
    assert "job.program.targets" in r.stderr and "250" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""


def test_a_job_above_the_axis_motion_limits_is_status_2_at_submit(running, tmp_path):
    # the simulated axis allows 500 mm/s (issue 11: this used to be accepted and fail at start)
    f = tmp_path / "fast.toml"
    f.write_text('kind = "iso230-2"\n[program]\nruns = 2\n[program.motion]\nvelocity_mm_s = 5000.0\n')
    r = axiscal("submit", str(f), "--wait", endpoint=running.endpoint)
    assert r.returncode == 2, r.stdout + r.stderr
    assert "job.program.motion.velocity_mm_s" in r.stderr and "500 mm/s" in r.stderr and "Traceback" not in r.stderr
    assert r.stdout == ""


def test_non_test_job_waits_and_exits_0(running):
    r = axiscal("submit", str(EXAMPLES / "move.toml"), "--wait", endpoint=running.endpoint)
    assert r.returncode == 0, r.stderr
    assert "done" in r.stdout


def test_pause_resume_cancel_through_the_cli(running, slow_job):
    ep = running.endpoint
    waiting = subprocess.Popen(axiscal_cmd() + ["submit", str(slow_job), "--wait", "--connect", ep],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    job_id = None
    try:
        deadline = time.monotonic() + 20
        while job_id is None:
            listing = json.loads(axiscal("jobs", "--json", "--active", endpoint=ep).stdout)["jobs"]
            job_id = next((j["job_id"] for j in listing if j["client"] == "axiscal-cli" and j["job"]["program"]["capture"]["dwell_s"] == 200.0), None)
            assert time.monotonic() < deadline, "the submitted job never showed up"
        _until(job_id, ep, "running")
        r = axiscal("pause", job_id, endpoint=ep)
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() == f"job {job_id}: pausing: the axis stops before its next move"  # the state after
        paused = _until(job_id, ep, "paused")
        time.sleep(0.3)
        assert _status(job_id, ep)["points_done"] == paused["points_done"]
        r = axiscal("resume", job_id, endpoint=ep)
        assert r.returncode == 0 and r.stdout.strip() == f"job {job_id}: resumed", r.stdout + r.stderr
        _until(job_id, ep, "running")
        r = axiscal("cancel", job_id, endpoint=ep)
        assert r.returncode == 0, r.stderr
        assert r.stdout.strip() in (f"job {job_id}: cancelled", f"job {job_id}: cancel requested; the job is still stopping")
        assert _until(job_id, ep, "cancelled")["run_id"]
        out, err = waiting.communicate(timeout=30)
        assert waiting.returncode == 1  # the run did not finish ok
        assert f"job {job_id} cancelled" in err and out == ""
        again = axiscal("cancel", job_id, endpoint=ep)
        assert again.returncode == 1 and "nothing to cancel" in _one_line_error(again)
        unknown = axiscal("pause", "j-nope", endpoint=ep)
        assert unknown.returncode == 2 and "no job" in _one_line_error(unknown)
    finally:
        if waiting.poll() is None:
            waiting.kill()
            waiting.wait()
        if job_id:
            axiscal("cancel", job_id, endpoint=ep)


@pytest.mark.parametrize("args, says", [(["results", "r20990101-000000-X-dead"], "unknown run"),
                                        (["results", "r-nope", "--json"], "unknown run"),
                                        (["fetch", "r20990101-000000-X-dead", "report.pdf", "--out", "-"], "unknown run"),
                                        (["status", "j-nope"], "no job"), (["cancel", "j-nope"], "no job"),
                                        (["resume", "j-nope", "--json"], "no job")], ids=lambda a: " ".join(a) if isinstance(a, list) else a)
def test_unknown_job_or_run_is_status_2_at_once(running, args, says):
    """The daemon answers "unknown run" / "no job" and the client exits 2 at once (before: results waited 10 s, exit 1)."""
    start = time.monotonic()
    r = axiscal(*args, endpoint=running.endpoint)
    took = time.monotonic() - start
    assert r.returncode == 2 and says in _one_line_error(r), r.stderr
    assert took < 5.0, f"{took:.1f} s"
    assert r.stdout == ""


def test_watch_shows_position_and_progress(running, slow_job):
    ep = running.endpoint
    r = axiscal("submit", str(slow_job), endpoint=ep)
    assert r.returncode == 0, r.stderr
    job_id = r.stdout.strip()
    try:
        info = _until(job_id, ep, "running")
        deadline = time.monotonic() + 20
        while _status(job_id, ep)["points_done"] < 1:
            assert time.monotonic() < deadline
            time.sleep(0.1)
        w = subprocess.Popen(axiscal_cmd() + ["watch", "--for", "2", "--connect", ep], stdout=subprocess.PIPE,
                             stderr=subprocess.PIPE, text=True)
        wait_connected(w, ep)
        time.sleep(1.0)  # its subscriptions follow the connection
        queued = axiscal("submit", str(EXAMPLES / "home.toml"), endpoint=ep).stdout.strip()  # a log line to show
        out, err = w.communicate(timeout=30)
        assert w.returncode == 0, err
        assert f"accepted job {queued}" in out  # the log tail
        assert job_id in out and info["run_id"] in out and "running" in out
        assert "Axis X" in out and "position" in out and " mm" in out
        done = int(out.split("/100 points")[0].split()[-1])
        assert 1 <= done <= 100
        assert re.search(r"ETA \d+:\d\d:\d\d", out) and re.search(r"Last point +#\d+ target [\d.]+ mm run \d [↑↓] +deviation [+-][\d.]+ µm", out)
        assert "Environment" in out and "hPa" in out
        after = _status(job_id, ep)["points_done"]
        assert done <= after
    finally:
        axiscal("cancel", job_id, endpoint=ep)
    status = axiscal("status", endpoint=ep)
    assert status.returncode == 0 and "daemon up" in status.stdout and "axis X:" in status.stdout


def test_watch_leaves_cleanly_on_ctrl_c(running):
    p = subprocess.Popen(axiscal_cmd() + ["watch", "--connect", running.endpoint], stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True)
    wait_connected(p, running.endpoint)  # Ctrl-C in the command, not during the interpreter's start
    time.sleep(0.5)
    p.send_signal(signal.SIGINT)
    out, err = p.communicate(timeout=20)
    assert p.returncode == 0, err
    assert "Traceback" not in err and "axiscal watch" in out


QUICK_TEST = """
kind = "iso230-2"
[program]
runs = 2
sequence = "linear"
[program.targets]
kind = "list"
positions_mm = [20.0, 40.0]
[program.capture]
kind = "dwell"
settle_s = 0.1
dwell_s = 0.2
samples = 3
"""


def test_submit_wait_exits_the_same_with_and_without_json(cell_processes, tmp_path):
    """A run that finishes ok but whose results never come (no worker): exit 3 both ways (before: 0 without --json)."""
    c = cell_processes()
    c.start_daemon()
    c.wait_up()
    job = tmp_path / "quick.toml"
    job.write_text(QUICK_TEST)
    text = axiscal("submit", str(job), "--wait", "--results-timeout", "1", endpoint=c.endpoint)
    as_json = axiscal("submit", str(job), "--wait", "--json", "--results-timeout", "1", endpoint=c.endpoint)
    assert text.returncode == as_json.returncode == 3, (text.stderr, as_json.stderr)
    for r in (text, as_json):
        assert "finished ok, but no results" in r.stderr and "no analysis worker" in r.stderr and "Traceback" not in r.stderr
    info = json.loads(as_json.stdout)  # the final JobInfo: the run id to fetch the results later
    assert info["state"] == "done" and info["run_id"].startswith("r")
    assert text.stdout.strip().startswith("r")



def test_the_cli_runs_as_a_module_where_no_script_was_installed():
    """``python -m axiscal.clients.cli`` is the fallback of every ``axiscal_cmd`` (tests and
    benchmarks); it had no ``__main__`` and failed with "cannot be directly executed"."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-m", "axiscal.clients.cli", "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert "analyze" in out.stdout
