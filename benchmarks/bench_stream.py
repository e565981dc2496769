"""The 10 kHz × 3-channel interferometer stream: publisher CPU against raw Zenoh, samples lost, latency.

Five publishers run at once (``--sequential``: one after the other), each as its own
process, each watched by a subscriber in this process (``SampleBatch`` decoded,
counted, timed). At once, every publisher is measured over the same windows, so a
machine shared with other work loads them alike and their ratios stay fair; one after
the other, on a quiet machine, none adds load to another's latency.

* ``raw Zenoh``: the lower bound — the same batches (the simulator's, encoded before
  the window) put as ready bytes on a declared publisher, each at its last sample's
  time;
* ``msgspec``: the same, but each batch built from the simulator's numpy arrays and
  encoded when it is due (``SampleBatch`` + ``msgspec`` per batch);
* ``simulator``: the simulator's own work for the daemon's telemetry, each when it is
  due, nothing published: the same batches, the axis state the daemon polls at 20 Hz
  (the driver's ``state()``), the environment at 1 Hz — physics a real instrument
  computes itself, which the simulated daemon pays too;
* ``daemon idle``: ``axiscal daemon`` on the built-in simulated cell at time scale 1
  (the instrument's real 10 kHz, batches of 100), no job, as a viewer watches it;
* ``daemon + test``: the same while the seed's ISO test (``_common.seed_program``, the
  one definition) runs — runner, journal, events and the stream together.

Measured per window (``--windows`` of ``--seconds`` each, after a warm-up): the
process's CPU (its POSIX CPU clock, ``_common.process_cpu_s``: user + system to the
nanosecond, % of one core) and, over all
windows, the latency = receive time − the time stamp of the batch's last sample (both
wall clock). Samples lost: gaps in ``first_index`` (each batch starts where the
previous ended) and, without a test, in ``seq`` (a capture's own reads draw numbers
from the same counter, so with a test ``seq`` skips by design).

Latency is measured the same way for every publisher: one subscriber callback of this
process per publisher (Zenoh's threads), the same definition, the same windows (all at
once: interleaved in time), batches of 100. One difference is by design: raw Zenoh puts
each ready batch when its last sample is due, so a late wake-up of that publisher counts
in its latency; the daemon's batch holds every sample that exists at its wake-up, so its
newest sample is never older than the wake-up. Raw Zenoh's p99 in the same run is the
floor of this bus on this machine at this load (the subscriber process and the 2 shared
cores included); the ratio p99 / raw p99 is printed beside the absolute bound.

The stream's own CPU is the daemon's minus the simulator's calls (median windows): the
thread CPU the ``sim`` publisher spends inside them, not its whole process — that also
holds 100 wake-ups a second and an idle Zenoh session, which raw Zenoh's row pays too, so
subtracting it (as the first measurement did; still printed) flatters the daemon. The
ratio to raw Zenoh is what issue 16 bounds (≤ 1.5×), with ≤ 10 % of a core for the
daemon while a test runs and p99 ≤ 2.5 ms. The daemon's remainder still holds the
encoding and publishing of its axis (~20 Hz, polled in the stream's wake-ups) and
environment (1 Hz) messages and its event loop, so the stream's share is, if anything,
overstated. The simulator's share is its physics only: ``_stream_block`` computes the
samples, their encoding (``bus/samples.py``, on first use) is the stream's.

    python benchmarks/bench_stream.py [--seconds 4] [--windows 5] [--only raw,daemon] [--sequential]
"""

from __future__ import annotations

import argparse
import asyncio
import inspect
import mmap
import os
import statistics
import struct as struct_mod
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import msgspec
import tomli_w
import zenoh
from _common import axiscal_cmd, free_port, process_cpu_s, seed_program, sim_config, sim_config_table

from axiscal.clients.client import client_config
from axiscal.schemas import Keys, SampleBatch

HERE = Path(__file__).resolve()
WARMUP_S = 1.5
BATCH = 100  # samples per batch, as the simulated driver sends them
MODES = {"raw": "raw Zenoh (bytes ready)", "msgspec": "msgspec-encoded per batch", "sim": "simulator only (its telemetry work, no publishing)",
         "daemon": "daemon idle", "job": "daemon + seed test running"}


class Counter:
    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.dec = msgspec.msgpack.Decoder(SampleBatch)
        self.batches = self.samples = self.seq_gaps = self.index_gap_samples = 0
        self.latency_ms: list[float] = []
        self.last_seq: int | None = None
        self.next_index: int | None = None
        self.counting = False

    def on_sample(self, sample: zenoh.Sample) -> None:
        now = time.time()
        b = self.dec.decode(sample.payload.to_bytes())
        with self.lock:
            if self.counting:
                if self.last_seq is not None and b.seq != self.last_seq + 1:
                    self.seq_gaps += b.seq - self.last_seq - 1
                if self.next_index is not None and b.first_index != self.next_index:
                    self.index_gap_samples += abs(b.first_index - self.next_index)
                self.batches += 1
                self.samples += len(b.t)
                if b.t:
                    self.latency_ms.append((now - b.t[-1]) * 1000.0)
            self.last_seq, self.next_index = b.seq, b.first_index + len(b.t)


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, int(q / 100 * len(values)))] if values else float("nan")


# ---------------------------------------------------------------- the comparison publishers (child process)


def _coro_result(coro):
    """A coroutine that never suspends (a simulated driver's call), run without an event loop."""
    try:
        coro.send(None)
    except StopIteration as done:
        return done.value
    raise RuntimeError("the simulated call suspended")


def publisher(mode: str, port: int, seconds: float, physics_file: str | None = None) -> None:
    """``raw``/``msgspec``/``sim`` for ``seconds``: the simulated interferometer's batches, each when due.

    ``sim`` adds up the thread CPU of the simulator's calls alone (``time.thread_time`` around
    them) in ``physics_file`` (8 bytes, memory-mapped: no system call per batch), which the
    parent reads at each window's edges."""
    from axiscal.bus import session_config
    from axiscal.bus.encoding import MSGPACK
    from axiscal.daemon.drivers.factory import build_instruments
    from axiscal.daemon.telemetry import AXIS_PERIOD_S, ENV_PERIOD_S
    from axiscal.schemas import encode

    import numpy as np

    with tempfile.TemporaryDirectory() as tmp:
        inst = build_instruments(sim_config(Path(tmp), port, 1.0, clock="scaled"))
    drv = inst.interferometer
    ifm = drv.ifm
    sb = getattr(drv, "_stream_block", None)
    if sb is None:  # a driver computing batch by batch
        stream_block = lambda k0, n: ifm.samples_k(k0 + np.arange(n))  # noqa: E731
    elif len(inspect.signature(sb).parameters) == 1:  # the driver before the block's payload (_stream_block(ks)): "before" runs
        stream_block = lambda k0, n: sb(k0 + np.arange(n))  # noqa: E731
    else:
        stream_block = sb
    session = zenoh.open(session_config([f"tcp/127.0.0.1:{port}"]))
    pub = session.declare_publisher(Keys().ifm_samples(), encoding=MSGPACK)  # as bus.Bus.publisher declares it
    n = int(seconds * ifm.sample_rate_hz / BATCH)
    k0 = ifm.index_at(time.time() + 3.0)  # the first batch after the pre-generation below
    ks = [k0 + BATCH * i + np.arange(BATCH, dtype=np.int64) for i in range(n)]

    def struct(i: int, b) -> SampleBatch:
        return SampleBatch(seq=i + 1, first_index=int(ks[i][0]), t=b.t.tolist(), ch1_mm=b.ch1.tolist(),
                           ch2_mm=b.ch2.tolist(), ch3_mm=b.ch3.tolist(), status=b.status.tolist())

    ready = [encode(struct(i, ifm.samples_k(k))) for i, k in enumerate(ks)] if mode == "raw" else []
    blocks = [ifm.samples_k(k) for k in ks] if mode == "msgspec" else []
    loop = asyncio.new_event_loop()
    motion = next(iter(inst.motion.values()))
    loop.run_until_complete(motion.connect())
    axis_every = round(AXIS_PERIOD_S * ifm.sample_rate_hz / BATCH)
    env_every = round(ENV_PERIOD_S * ifm.sample_rate_hz / BATCH)
    physics = mmap.mmap(os.open(physics_file, os.O_RDWR), 8) if physics_file else None
    spent = 0.0
    for i, k in enumerate(ks):
        delay = float(k[-1]) / ifm.sample_rate_hz - time.time()
        if delay > 0:
            time.sleep(delay)
        if mode == "raw":
            pub.put(ready[i])
        elif mode == "msgspec":
            pub.put(encode(struct(i, blocks[i])))
        else:  # the simulator's work for the daemon's telemetry: the batch (as the driver's stream makes it), the axis state, the environment
            t0 = time.thread_time()
            stream_block(int(k[0]), BATCH)  # the samples only: their encoding is the stream's work
            if i % axis_every == 0:
                _coro_result(motion.state())
            if i % env_every == 0:
                ifm.environment_reading()
            spent += time.thread_time() - t0
            if physics is not None:
                struct_mod.pack_into("d", physics, 0, spent)
    session.close()


# ---------------------------------------------------------------- one measured publisher (this process)


def start(mode: str, port: int, tmp: Path, total_s: float, physics_file: Path) -> subprocess.Popen:
    if mode in ("daemon", "job"):
        # "scaled": the stream must flow while the cell is idle (a lockstep cell pauses it)
        path = tmp / "cell.toml"
        path.write_text(tomli_w.dumps(sim_config_table(tmp / "var", port, 1.0, clock="scaled")), encoding="utf-8")
        cmd = axiscal_cmd() + ["daemon", "--config", str(path), "--log-level", "warning"]
    else:
        cmd = [sys.executable, str(HERE), "--publisher", mode, "--port", str(port), "--seconds", str(total_s),
               "--physics-file", str(physics_file)]
    return subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})


def submit_seed_job(session: zenoh.Session) -> None:
    """The seed's test (its one definition); at time scale 1 it outlasts the windows."""
    from axiscal.schemas import Accepted, IsoTestJob, JobRequest, SubmitReply, encode

    req = encode(JobRequest(job=IsoTestJob(program=seed_program()), client="bench"))
    replies = [r.ok.payload.to_bytes() for r in session.get(Keys().jobs_submit(), payload=req, timeout=10) if r.ok]
    reply = msgspec.msgpack.decode(replies[0], type=SubmitReply)
    assert isinstance(reply, Accepted), reply


class Run:
    """One publisher under test: its process, a session of ours connected to it, its counter."""

    def __init__(self, mode: str, tmp: Path, total_s: float) -> None:
        self.mode, self.port, self.counter = mode, free_port(), Counter()
        (tmp / mode).mkdir()
        self.physics_file = tmp / mode / "physics"
        self.physics_file.write_bytes(bytes(8))
        self.proc = start(mode, self.port, tmp / mode, total_s, self.physics_file)
        self.session: zenoh.Session | None = None
        self.sub = None
        self.cpu: list[float] = []
        self.physics: list[float] = []  # sim: the simulator's calls alone, % of a core per window

    def physics_s(self) -> float:
        return struct_mod.unpack("d", self.physics_file.read_bytes())[0]

    def connect(self, deadline: float) -> None:
        while self.session is None:
            try:
                self.session = zenoh.open(client_config([f"tcp/127.0.0.1:{self.port}"]))
            except zenoh.ZError:
                assert time.monotonic() < deadline and self.proc.poll() is None, f"{self.mode}: cannot connect"
                time.sleep(0.2)
        if self.mode != "sim":
            self.sub = self.session.declare_subscriber(Keys().ifm_samples(),
                                                       zenoh.handlers.Callback(self.counter.on_sample, lambda: None))

    def flowing(self) -> bool:
        return self.mode == "sim" or self.counter.last_seq is not None

    def close(self) -> None:
        if self.sub is not None:
            self.sub.undeclare()
        if self.session is not None:
            self.session.close()
        self.proc.terminate()
        self.proc.wait(20)

    def result(self, wall: float) -> dict:
        c, lat = self.counter, self.counter.latency_ms
        return {
            "cpu": self.cpu, "physics": self.physics, "samples": c.samples, "rate_hz": c.samples / wall,
            "lost_batches": 0 if self.mode == "job" else c.seq_gaps, "lost_samples": c.index_gap_samples,
            "p50_ms": statistics.median(lat) if lat else float("nan"), "p99_ms": pct(lat, 99),
            "max_ms": max(lat) if lat else float("nan"),
        }


def measure(modes: list[str], windows: int, seconds: float) -> dict[str, dict]:
    """The publishers of ``modes`` at once: the same windows, so each sees the same machine load."""
    total = 3.0 + WARMUP_S + windows * seconds + 40.0
    with tempfile.TemporaryDirectory() as tmp:
        runs = [Run(m, Path(tmp), total) for m in modes]
        try:
            deadline = time.monotonic() + 60
            for r in runs:
                r.connect(deadline)
            t_sim = time.monotonic() + 3.0  # the comparison publishers' pre-generation lead
            while not all(r.flowing() for r in runs) or time.monotonic() < t_sim:
                assert time.monotonic() < deadline, f"no sample batch within 60 s from {[r.mode for r in runs if not r.flowing()]}"
                time.sleep(0.05)
            for r in runs:
                if r.mode == "job":
                    submit_seed_job(r.session)
            time.sleep(WARMUP_S)  # imports done, loops settled, the test under way
            pids = [r.proc.pid for r in runs]
            for r in runs:
                with r.counter.lock:
                    r.counter.counting = True
            for _ in range(windows):
                c0, s0, t0 = [process_cpu_s(p) for p in pids], [r.physics_s() for r in runs], time.monotonic()
                time.sleep(seconds)
                c1, s1, t1 = [process_cpu_s(p) for p in pids], [r.physics_s() for r in runs], time.monotonic()
                for r, a, b, x, y in zip(runs, c0, c1, s0, s1):
                    r.cpu.append((b - a) / (t1 - t0) * 100.0)
                    r.physics.append((y - x) / (t1 - t0) * 100.0)
            for r in runs:
                with r.counter.lock:
                    r.counter.counting = False
        finally:
            for r in runs:
                r.close()
    return {r.mode: r.result(windows * seconds) for r in runs}


def spread(values: list[float]) -> str:
    return f"{statistics.median(values):.2f} ({min(values):.2f}–{max(values):.2f})"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=4.0, help="length of one measurement window (default 4 s)")
    ap.add_argument("--windows", type=int, default=5, help="measurement windows (default 5)")
    ap.add_argument("--only", default="", help=f"comma list of publishers ({', '.join(MODES)}; default all)")
    ap.add_argument("--sequential", action="store_true",
                    help="run the publishers one after the other (a quiet machine; default: all at once)")
    ap.add_argument("--publisher", choices=("raw", "msgspec", "sim"), help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--physics-file", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.publisher:
        publisher(args.publisher, args.port, args.seconds, args.physics_file)
        return 0
    modes = [m for m in MODES if not args.only or m in args.only.split(",")]
    load = os.getloadavg()[0]
    if args.sequential:
        results = {m: measure([m], args.windows, args.seconds)[m] for m in modes}
    else:
        results = measure(modes, args.windows, args.seconds)
    how = "one after the other" if args.sequential else "all at once, measured over the same windows"
    print(f"## 10 kHz x 3-channel stream, batches of {BATCH} (time scale 1; publishers {how}: {args.windows} windows "
          f"of {args.seconds:g} s; load average {load:.1f} at start on {os.cpu_count()} cores)")
    print()
    print("| publisher | samples received | rate (Hz) | batches lost | samples lost | CPU (% of a core): median (min–max) "
          "| latency p50 (ms) | p99 (ms) | max (ms) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|")
    for m, r in results.items():
        if m == "sim":
            print(f"| {MODES[m]} | – | – | – | – | {spread(r['cpu'])} | – | – | – |")
            continue
        print(f"| {MODES[m]} | {r['samples']} | {r['rate_hz']:.0f} | {r['lost_batches']} | {r['lost_samples']} | "
              f"{spread(r['cpu'])} | {r['p50_ms']:.2f} | {r['p99_ms']:.2f} | {r['max_ms']:.2f} |")
    print()
    med = {m: statistics.median(r["cpu"]) for m, r in results.items()}
    verdicts = []
    if "raw" in med and "msgspec" in med:
        print(f"msgspec-encoded / raw Zenoh: {med['msgspec'] / med['raw']:.2f}x")
    if "sim" in med:
        phys = statistics.median(results["sim"]["physics"])
        print(f"the simulator's calls alone (thread CPU around them): {spread(results['sim']['physics'])} % of a core, "
              f"of its process's {med['sim']:.2f} % (the rest: its wake-ups and its Zenoh session, which raw Zenoh pays too)")
    if "daemon" in med and "sim" in med:
        loose = med["daemon"] - med["sim"]
        if "raw" in med:  # as issue 16's first measurement had it: the simulator's whole process subtracted
            print(f"(the daemon minus the simulator's whole process: {med['daemon']:.2f} - {med['sim']:.2f} = {loose:.2f} % "
                  f"= {loose / med['raw']:.2f}x raw Zenoh — flatters: raw Zenoh's row holds wake-ups and a session too)")
        stream = med["daemon"] - phys
        line = f"the daemon's stream without the simulator's calls: {med['daemon']:.2f} - {phys:.2f} = {stream:.2f} % of a core"
        if "raw" in med:
            ratio = stream / med["raw"]
            line += f" = {ratio:.2f}x raw Zenoh (goal <= 1.5x)"
            verdicts.append(("stream <= 1.5x raw Zenoh", ratio <= 1.5))
        print(line)
    if "job" in med:
        print(f"the daemon while the seed test runs: {med['job']:.2f} % of a core (goal <= 10 %)")
        verdicts.append(("<= 10 % of a core while a test runs", med["job"] <= 10.0))
    if "raw" in results:
        floor = results["raw"]
        for m in ("msgspec", "daemon", "job"):
            if m in results:
                print(f"{MODES[m]}: latency p50 {results[m]['p50_ms']:.2f} ms = {results[m]['p50_ms'] / floor['p50_ms']:.2f}x raw Zenoh's, "
                      f"p99 {results[m]['p99_ms']:.2f} ms = {results[m]['p99_ms'] / floor['p99_ms']:.2f}x raw Zenoh's "
                      f"{floor['p99_ms']:.2f} ms in the same run (the bus's own floor here)")
    for m in ("daemon", "job"):
        if m in results:
            verdicts.append((f"{MODES[m]}: p99 <= 2.5 ms", results[m]["p99_ms"] <= 2.5))
            verdicts.append((f"{MODES[m]}: 0 samples lost", results[m]["lost_samples"] == 0 and results[m]["lost_batches"] == 0))
    print()
    for what, ok in verdicts:
        print(f"- {what}: {'met' if ok else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
