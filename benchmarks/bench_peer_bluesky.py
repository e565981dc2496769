"""Orchestration per captured point, durable: axiscal's daemon against Bluesky's RunEngine (issue 16 goal 1).

The plan: the seed's program (``_common.seed_program``: 10 targets × 5 runs, pendulum,
both directions, 1 mm overrun) with zero settle and zero dwell and one reading per
capture, i.e. 100 captured points and 112 moves (2 to the datum, 110 of the plan).

* axiscal: ``axiscal daemon`` as its own process on the built-in simulated cell (the real
  simulator, lockstep clock) at time scale 10 000 — the contract's largest
  (``schemas.common.TIME_SCALE_MAX``; the issue quoted 1e5, which RunStart refuses). A
  bus client of this process submits the job and takes the time from the submit to the
  RunStop it receives. Every point is fsynced in the run journal before it is published.
* Bluesky: ``RunEngine`` + ``ophyd.sim.SynAxis`` (instant moves) + a ``SynSignal``
  reading the motor, the same positions, ``trigger_and_read`` at every capture, and a
  subscriber that writes every document as one JSON line, flushed and fsynced
  (:class:`JsonlWriter`): each event is durable before the next message runs.

Per captured point = (wall time of one run) / 100, over ``--repeats`` runs of each,
interleaved (bluesky, axiscal, bluesky, …) so both see the same load on this shared
machine; min/median/max over the repeats, and the ratio of the medians. A second table
gives the spread of single points: the time between two consecutive captured points
(axiscal: PointCaptured events received by the bus client; Bluesky: event documents
written), pooled over the runs. CPU per point
(the daemon process's user + system time; the Bluesky process's own) is printed too:
it depends less on what else the machine is doing. The axiscal wall includes the paced
physics at the time scale (the S-curve moves and servo settling / 10 000), printed beside it.

    python benchmarks/bench_peer_bluesky.py               # 5 repeats each, ~1 minute
    python benchmarks/bench_peer_bluesky.py --repeats 9
    python benchmarks/bench_peer_bluesky.py --counts      # what a point is made of (no peer, no times)

``--counts`` runs the same plan on a daemon started through ``_daemon_counts.py`` and prints
per captured point: fsyncs, event-loop iterations, worker-thread hops, Zenoh puts,
MessagePack encodes, simulator calls and SQLite statements (the counters cost time, so
this mode prints no ratio).

Needs the optional ``bench`` extra (``pip install -e '.[bench]'``: bluesky, ophyd);
without it the script says so and exits 0.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from _common import DaemonProcess, free_port, seed_program, sim_config_table, spread

from axiscal.daemon.sequencer.estimate import estimate, move_path
from axiscal.schemas import DwellCapture, TestProgram

TIME_SCALE = 10_000.0


def the_program() -> TestProgram:
    return seed_program(capture=DwellCapture(settle_s=0.0, dwell_s=0.0, samples=1))


# ---- the peer ---------------------------------------------------------------------------------


class JsonlWriter:
    """A Bluesky subscriber: every document one JSON line, flushed and fsynced before it returns."""

    def __init__(self, path: Path):
        self.f = open(path, "w", encoding="utf-8")

    def __call__(self, name: str, doc: dict) -> None:
        self.f.write(json.dumps({"name": name, "doc": doc}, default=repr) + "\n")
        self.f.flush()
        os.fsync(self.f.fileno())

    def close(self) -> None:
        self.f.close()


class Peer:
    def __init__(self, moves: list[tuple[float, bool]], tmp: Path):
        from bluesky import RunEngine
        from ophyd.sim import SynAxis, SynSignal

        self.moves, self.tmp, self.n = moves, tmp, 0
        self.RE = RunEngine({}, context_managers=[])
        self.motor = SynAxis(name="x")
        self.ifm = SynSignal(func=lambda: self.motor.readback.get(), name="ifm")

    def plan(self):
        from bluesky import plan_stubs as bps
        from bluesky import preprocessors as bpp

        @bpp.run_decorator(md={"plan_name": "iso230-2 seed, zero dwell"})
        def inner():
            for pos, capture in self.moves:
                yield from bps.mv(self.motor, pos)
                if capture:
                    yield from bps.trigger_and_read([self.ifm, self.motor])

        return inner()

    def run(self) -> tuple[float, float, list[float]]:
        """(wall s, CPU s, times the event documents were written) of one run of the plan."""
        self.n += 1
        writer = JsonlWriter(self.tmp / f"bluesky-{self.n}.jsonl")
        events: list[float] = []
        token = self.RE.subscribe(writer)  # first: each event is durable before the next subscriber sees it
        token2 = self.RE.subscribe(lambda name, doc: events.append(time.perf_counter()) if name == "event" else None)
        try:
            c0, t0 = time.process_time(), time.perf_counter()
            self.RE(self.plan())
            t1, c1 = time.perf_counter(), time.process_time()
        finally:
            self.RE.unsubscribe(token)
            self.RE.unsubscribe(token2)
            writer.close()
        return t1 - t0, c1 - c0, events


# ---- what a point is made of ----------------------------------------------------------------------


def counts(repeats: int) -> int:
    """The plan ``repeats`` times on a counting daemon (``_daemon_counts.py``): calls per captured point."""
    import signal

    program = the_program()
    n_points = sum(c for _, c in move_path(program))
    with tempfile.TemporaryDirectory(prefix="axiscal-peer-counts-") as tmpd:
        tmp = Path(tmpd)
        out = tmp / "counts.json"
        os.environ["AXISCAL_BENCH_COUNTS"] = str(out)
        launcher = [sys.executable, str(Path(__file__).with_name("_daemon_counts.py"))]

        def snapshot(d: DaemonProcess) -> dict:
            out.unlink(missing_ok=True)
            d.proc.send_signal(signal.SIGUSR1)
            deadline = time.monotonic() + 10
            while time.monotonic() < deadline:
                try:
                    return json.loads(out.read_text(encoding="utf-8"))
                except (OSError, ValueError):  # not there yet, or half written
                    time.sleep(0.05)
            raise SystemExit("the counting daemon did not write its counts")

        with DaemonProcess(sim_config_table(tmp / "var", free_port(), TIME_SCALE), tmp, launcher=launcher) as d:
            d.run(program)  # warm-up: homes the axis
            before = snapshot(d)
            for _ in range(repeats):
                _, times, stop = d.run(program)
                if stop.status != "ok" or len(times) != n_points:
                    print(f"axiscal run ended {stop.status} with {len(times)} points: {stop.reason}")
                    return 1
            after = snapshot(d)
    pts = repeats * n_points
    print(f"Calls per captured point: the plan of bench_peer_bluesky ({n_points} points), {repeats} runs after a warm-up, "
          f"daemon process (lockstep ×{TIME_SCALE:g}) with counters (benchmarks/_daemon_counts.py)")
    print()
    print("| per captured point | count | wall inside (ms) |")
    print("|---|---:|---:|")
    c0, c1, s0, s1 = before["counts"], after["counts"], before["seconds"], after["seconds"]
    for key in sorted(c1, key=lambda k: -(c1[k] - c0.get(k, 0))):
        n = c1[key] - c0.get(key, 0)
        if n:
            inside = (s1.get(key, 0.0) - s0.get(key, 0.0)) / pts * 1e3
            print(f"| {key} | {n / pts:.2f} | {f'{inside:.3f}' if key in s1 else '–'} |")
    return 0


# ---- the table ----------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5, help="measured runs of each (after one warm-up run each)")
    ap.add_argument("--counts", action="store_true", help="count the calls a captured point is made of (axiscal only)")
    a = ap.parse_args(argv)
    if a.counts:
        return counts(a.repeats)
    try:
        import bluesky  # noqa: F401
        import ophyd  # noqa: F401
    except ImportError as exc:
        print(f"SKIP bench_peer_bluesky: the optional `bench` extra is not installed ({exc}); "
              f"pip install -e '.[bench]' to measure the peer")
        return 0
    import psutil

    program = the_program()
    moves = move_path(program)  # the runner's moves, datum approach first
    n_points = sum(c for _, c in moves)
    with tempfile.TemporaryDirectory(prefix="axiscal-peer-") as tmpd:
        tmp = Path(tmpd)
        peer = Peer(moves, tmp)
        table = sim_config_table(tmp / "var", free_port(), TIME_SCALE)
        ax_wall, ax_cpu, bs_wall, bs_cpu, ax_gap, bs_gap = [], [], [], [], [], []
        with DaemonProcess(table, tmp) as d:
            proc = psutil.Process(d.proc.pid)
            wall, times, stop = d.run(program)  # warm-up: homes the axis, imports, first journal
            if stop.status != "ok" or len(times) != n_points:
                print(f"axiscal warm-up run ended {stop.status} with {len(times)} points: {stop.reason}")
                return 1
            peer.run()
            for _ in range(a.repeats):
                w, c, ev = peer.run()
                if len(ev) != n_points:
                    print(f"bluesky wrote {len(ev)} events, expected {n_points}")
                    return 1
                bs_wall.append(w / n_points)
                bs_cpu.append(c / n_points)
                bs_gap += [b - a for a, b in zip(ev, ev[1:])]
                cpu0 = proc.cpu_times()
                wall, times, stop = d.run(program)
                cpu1 = proc.cpu_times()
                if stop.status != "ok" or len(times) != n_points:
                    print(f"axiscal run ended {stop.status} with {len(times)} points: {stop.reason}")
                    return 1
                ax_wall.append(wall / n_points)
                ax_gap += [b - a for a, b in zip(times, times[1:])]
                ax_cpu.append((cpu1.user - cpu0.user + cpu1.system - cpu0.system) / n_points)
    bound = estimate(program)
    physics_ms = bound.total_s / TIME_SCALE / n_points * 1e3

    import bluesky as bs
    import ophyd as oph

    print(f"Orchestration per captured point, durable: seed program 10 × 5 pendulum, zero settle/dwell, 1 reading, "
          f"{n_points} points / {len(moves)} moves; {a.repeats} runs each (after a warm-up), interleaved")
    print(f"axiscal: daemon process, simulated cell, lockstep clock ×{TIME_SCALE:g}, point fsynced in the journal before it is published")
    print(f"Bluesky {bs.__version__} RunEngine + ophyd {oph.__version__} SynAxis/SynSignal + JSONL writer (flush + fsync per document)")
    print()
    print("| per captured point | min (ms) | median (ms) | max (ms) |")
    print("|---|---:|---:|---:|")
    for label, vals in (("axiscal, wall", ax_wall), ("Bluesky, wall", bs_wall), ("axiscal, daemon CPU", ax_cpu),
                        ("Bluesky, process CPU", bs_cpu)):
        lo, med, hi = spread(vals)
        print(f"| {label} | {lo * 1e3:.2f} | {med * 1e3:.2f} | {hi * 1e3:.2f} |")
    print()
    print("| between two captured points, all runs (a point published / an event written) | min (ms) | median (ms) | max (ms) |")
    print("|---|---:|---:|---:|")
    for label, vals in (("axiscal (PointCaptured received on the bus)", ax_gap), ("Bluesky (event document written)", bs_gap)):
        lo, med, hi = spread(vals)
        print(f"| {label} | {lo * 1e3:.2f} | {med * 1e3:.2f} | {hi * 1e3:.2f} |")
    ratio = spread(ax_wall)[1] / spread(bs_wall)[1]
    cpu_ratio = spread(ax_cpu)[1] / spread(bs_cpu)[1]
    print()
    print(f"machine load (1-min average) at the end: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"of the axiscal wall, paced physics (S-curve bound {bound.total_s:.1f} s / ×{TIME_SCALE:g}): {physics_ms:.3f} ms per point")
    print(f"ratio axiscal / Bluesky (medians): wall {ratio:.2f}×, CPU {cpu_ratio:.2f}× — target ≤ 1.0×: "
          f"{'met' if ratio <= 1.0 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
