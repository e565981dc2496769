"""What the benchmarks share: the seed's program, a loopback simulated cell, one job watched on the bus.

The seed's program is read from its one definition, ``examples/seed-pendulum-10x5.toml``
(the job file a user submits), through the client's job-file loader, so a benchmark runs
exactly what the README documents. The scripts run from a checkout (``python
benchmarks/bench_x.py``), which puts this folder on ``sys.path``.
"""

from __future__ import annotations

import asyncio
import socket
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import msgspec

from axiscal.daemon.config import CellConfig, parse_config
from axiscal.schemas import CapturedPoint, RunStart, RunStop, TestProgram

ROOT = Path(__file__).resolve().parents[1]
SEED_JOB_FILE = ROOT / "examples" / "seed-pendulum-10x5.toml"


def seed_program(**changes: Any) -> TestProgram:
    """The seed's program (thesis §6.1.3), with some fields changed (shortened, another capture)."""
    from axiscal.clients import load_job

    return msgspec.structs.replace(load_job(SEED_JOB_FILE).job.program, **changes)


def process_cpu_s(pid: int) -> float:
    """CPU seconds (user + system, every thread, also those that ended) another process has used so
    far, to the nanosecond: its POSIX process CPU clock (clock_getcpuclockid(3); on Linux the clock
    id is ``(~pid << 3) | 2``, MAKE_PROCESS_CPUCLOCK(pid, CPUCLOCK_SCHED) in the kernel's
    posix-cpu-timers). psutil's ``cpu_times`` counts clock ticks (10 ms): over a 4 s window that
    is 0.25 % of a core, a tenth of raw Zenoh's whole stream. Elsewhere psutil's ticks."""
    try:
        return time.clock_gettime(((~pid) << 3) | 2)
    except (OSError, OverflowError, AttributeError):
        import psutil

        t = psutil.Process(pid).cpu_times()
        return t.user + t.system


def axiscal_cmd() -> list[str]:
    """The installed ``axiscal`` command (or the module, where no script was installed)."""
    exe = Path(sys.executable).with_name("axiscal")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "axiscal.clients.cli"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def sim_config_table(data_dir: Path, port: int, time_scale: float, **simulator: Any) -> dict[str, Any]:
    """The built-in simulated cell as a config table: one axis ``X``, not homed at start, on ``port``.

    ``simulator`` overrides the simulator's options (``seed``, ``clock``); everything else is
    the default. A table, so a script can write it as the daemon's TOML file too.
    """
    table: dict[str, Any] = {
        "data_dir": str(data_dir), "time_scale": time_scale,
        "axes": {"X": {"driver": "sim", "home_on_start": False}},
        "zenoh": {"listen": [f"tcp/127.0.0.1:{port}"]},
    }
    if simulator:
        table["simulator"] = simulator
    return table


def sim_config(data_dir: Path, port: int, time_scale: float, **simulator: Any) -> CellConfig:
    return parse_config(sim_config_table(data_dir, port, time_scale, **simulator), "benchmark")


@dataclass
class JobRun:
    start: RunStart
    stop: RunStop
    points: list[CapturedPoint]
    wall_s: float  # submit sent → RunStop received by a bus client (real seconds)
    start_mm: float  # axis position when the run began (after homing, if asked)
    timing: Any  # the runner's own clock: motion, settle and dwell time (daemon.last_timing)
    lag_dropped_s: float = 0.0  # real seconds a lockstep clock let go after stalls (LockstepClock.dropped_s)

    @property
    def cycle_s(self) -> float:
        """RunStart → RunStop on the daemon's clock (simulated seconds)."""
        return self.stop.time - self.start.time


async def run_job(program: TestProgram, cfg: CellConfig, *, home: bool = True, timeout_s: float = 3600.0) -> JobRun:
    """One ISO 230-2 job on a fresh in-process daemon, watched by a bus client of this process.

    ``home``: enable and home the axis first, so the run measures only the test itself.
    """
    import zenoh

    from axiscal.bus.session import session_config
    from axiscal.daemon.drivers.factory import build_instruments
    from axiscal.daemon.service import Daemon
    from axiscal.schemas import Accepted, IsoTestJob, JobRequest, Keys, PointCaptured, RunEvent, SubmitReply, encode

    cell = build_instruments(cfg)
    daemon = Daemon(cfg, cell=cell)
    await daemon.start()
    if home:
        await cell.motion["X"].enable()
        await cell.motion["X"].home()
    start_mm = (await cell.motion["X"].state()).position_mm
    lag0 = getattr(cell.clock, "dropped_s", 0.0)
    client = zenoh.open(session_config(connect=cfg.zenoh.listen))
    loop = asyncio.get_running_loop()
    done = asyncio.Event()
    events: list = []
    dec = msgspec.msgpack.Decoder(RunEvent)

    def on_event(sample) -> None:
        ev = dec.decode(sample.payload.to_bytes())

        def handle() -> None:
            events.append(ev)
            if isinstance(ev, RunStop):
                done.set()

        loop.call_soon_threadsafe(handle)

    keys = Keys()
    sub = client.declare_subscriber(keys.run_events("*"), zenoh.handlers.Callback(on_event, lambda: None))
    await asyncio.sleep(0.5)  # until the subscription reaches the daemon (issue 16: a handshake)
    try:
        req = encode(JobRequest(job=IsoTestJob(program=program), client="bench"))
        t0 = time.perf_counter()
        replies = await asyncio.to_thread(
            lambda: [r.ok.payload.to_bytes() for r in client.get(keys.jobs_submit(), payload=req, timeout=10) if r.ok])
        reply = msgspec.msgpack.decode(replies[0], type=SubmitReply)
        if not isinstance(reply, Accepted):
            raise SystemExit(f"job rejected: {reply}")
        await asyncio.wait_for(done.wait(), timeout_s)
        wall = time.perf_counter() - t0
    finally:
        sub.undeclare()
        client.close()
        await daemon.stop()
    return JobRun(start=next(e for e in events if isinstance(e, RunStart)),
                  stop=next(e for e in events if isinstance(e, RunStop)),
                  points=[e.point for e in events if isinstance(e, PointCaptured)],
                  wall_s=wall, start_mm=start_mm, timing=daemon.last_timing,
                  lag_dropped_s=getattr(cell.clock, "dropped_s", 0.0) - lag0)


# ---- a daemon as its own process (issue 16: the peer benchmark measures the real process) ----------


class DaemonProcess:
    """``axiscal daemon`` on a config table, as its own process, with a bus client of this one.

    ``with DaemonProcess(table) as d:`` starts it and waits until it answers a job listing;
    :meth:`run` submits one ISO test and waits for its RunStop. ``d.proc`` is the Popen (its
    pid for CPU times).
    """

    def __init__(self, table: dict[str, Any], tmp: Path, launcher: list[str] | None = None):
        self.table, self.tmp = table, tmp
        self.launcher = launcher  # instead of the axiscal script (bench_peer_bluesky --counts: _daemon_counts.py)

    def __enter__(self) -> "DaemonProcess":
        import os
        import subprocess
        import sys

        import tomli_w
        import zenoh

        from axiscal.clients.client import client_config
        from axiscal.schemas import JobList, Keys

        path = self.tmp / "cell.toml"
        path.write_text(tomli_w.dumps(self.table), encoding="utf-8")
        cmd = self.launcher or axiscal_cmd()
        self.proc = subprocess.Popen(cmd + ["daemon", "--config", str(path), "--log-level", "warning"],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.keys = Keys()
        deadline = time.monotonic() + 60
        self.session = None
        while True:
            if self.proc.poll() is not None:
                raise SystemExit(f"the daemon exited: {self.proc.stderr.read().decode()[-2000:]}")
            try:
                if self.session is None:
                    self.session = zenoh.open(client_config(list(self.table["zenoh"]["listen"])))
                replies = [r.ok.payload.to_bytes() for r in self.session.get(self.keys.jobs(), payload=b"\x80", timeout=2) if r.ok]
                if replies:
                    msgspec.msgpack.decode(replies[0], type=JobList)
                    break
            except zenoh.ZError:
                pass
            if time.monotonic() > deadline:
                raise SystemExit("the daemon did not answer within 60 s")
            time.sleep(0.2)
        return self

    def __exit__(self, *exc) -> None:
        if self.session is not None:
            self.session.close()
        self.proc.terminate()
        self.proc.wait(30)

    def run(self, program: TestProgram, timeout_s: float = 600.0) -> tuple[float, list[float], RunStop]:
        """Submit ``program``; (submit → RunStop seconds, receive times of its PointCaptured events, the RunStop)."""
        import threading

        import zenoh

        from axiscal.schemas import Accepted, IsoTestJob, JobRequest, PointCaptured, RunEvent, SubmitReply, encode

        done = threading.Event()
        got: list = []
        dec = msgspec.msgpack.Decoder(RunEvent)

        def on_event(sample) -> None:
            ev = dec.decode(sample.payload.to_bytes())
            got.append((time.perf_counter(), ev))
            if isinstance(ev, RunStop):
                done.set()

        sub = self.session.declare_subscriber(self.keys.run_events("*"), zenoh.handlers.Callback(on_event, lambda: None))
        time.sleep(0.3)  # the subscription reaches the daemon
        try:
            req = encode(JobRequest(job=IsoTestJob(program=program), client="bench"))
            t0 = time.perf_counter()
            replies = [r.ok.payload.to_bytes() for r in self.session.get(self.keys.jobs_submit(), payload=req, timeout=10) if r.ok]
            reply = msgspec.msgpack.decode(replies[0], type=SubmitReply)
            if not isinstance(reply, Accepted):
                raise SystemExit(f"job rejected: {reply}")
            if not done.wait(timeout_s):
                raise SystemExit(f"no RunStop within {timeout_s:g} s")
            t1 = time.perf_counter()
        finally:
            sub.undeclare()
        stop = next(ev for _, ev in got if isinstance(ev, RunStop))
        return t1 - t0, [t for t, ev in got if isinstance(ev, PointCaptured)], stop


def spread(values: list[float]) -> tuple[float, float, float]:
    """(min, median, max) of repeated measurements."""
    import statistics

    return min(values), statistics.median(values), max(values)


async def seed_run_store(data_dir: Path, port: int, time_scale: float = 10000.0) -> Path:
    """The seed's program run once on the in-process simulated cell, its journal turned into the
    Parquet store as the worker does it (``write_store``), numbered as a draft certificate:
    a run directory ``build_artefacts`` takes, for benchmarks of the certificate path alone."""
    from axiscal.schemas.certificate import CertificateRecord
    from axiscal.store.certificate import write_certificate
    from axiscal.store.journal import read_points, run_dir, sample_replay
    from axiscal.store.parquet import write_store

    cfg = sim_config(data_dir, port, time_scale)
    job = await run_job(seed_program(), cfg)
    d = run_dir(cfg.data_dir, job.start.run_id)
    samples = sample_replay(job.start.run_id, d)
    write_store(d, job.start, job.stop, read_points(d), samples.windows, list(samples.env), "benchmark (not verified)")
    write_certificate(d, CertificateRecord(number="AXC-BENCH-000001", assigned_at="2026-01-01T00:00:00Z"))
    return d
