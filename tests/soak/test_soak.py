"""Soak: 50 back-to-back tests on the simulator with three viewers attached; daemon and worker as processes.

What must hold after the warm-up (the first ``WARM_UP`` jobs done, for the worker the first
``WARM_UP`` artefact sets made): the daemon's and the worker's resident memory grow by at
most ``RSS_BOUND_MB`` (per process) and their open files by at most ``FD_BOUND`` over the rest; every run ends ok with all its points, in the
journal and in the viewers' event streams; every run has its complete artefact set
(the worker's manifest and the certificate).

Tiny programs (2 targets × 2 runs, 0.2 s dwell) at time scale 2000, so the whole soak
takes about a minute; the worker makes no plots (``--plots none``), the PDF and the
data files it does make. The memory per certificate itself is measured where it is made:
``tests/evaluation/test_pdf_memory.py`` (in-process, per document) and
``benchmarks/bench_certificate.py`` (RSS slope over hundreds of artefact sets).
"""

from __future__ import annotations

import asyncio
import time

import psutil
import pytest

from axiscal.store.journal import run_dir
from axiscal.artefacts import read_manifest
from axiscal.schemas import DwellCapture, IsoTestJob, Motion, PointCaptured, RunStop, TargetList, TestProgram
from tests.support.events import EventRecorder
from tests.support.faults import Process, base_config, connect_when_up, wait_workers

JOBS = 50
WARM_UP = 10
#: growth allowed after the warm-up, per process. The daemon measured < 2 MB. The worker grew
#: 0.27 MB per artefact set (a new WeasyPrint FontConfiguration per PDF) until issue 16, then
#: +2–13 MB: builds ran on whichever thread of the loop's pool was free, each thread with its own
#: glibc arena grown to a build's high-water mark (more threads busy under load: the +13 MB beside
#: the other xdist worker), and ~19 KiB per PDF leaked by WeasyPrint for a `tabular-nums` in the
#: stylesheet. One build thread and no font features (issue 16 goal 4): +1.8 MB over 20 artefact
#: sets of a 30-job probe beside another soak (before: +4.8 MB, 15 MB higher throughout). The
#: leak per document is pinned exactly by tests/worker/test_memory.py. List markers without
#: WeasyPrint's UA `tabular-nums`, its font names freed, pyarrow's pool released after each build
#: (issue 16 goal 4, h16rss): −1.5, −0.6 and −2.6 MB over the 40 sets after the warm-up (main: +2.1);
#: 4 MB leaves room for one pymalloc/mimalloc arena step (+1–2.8 MB seen once in 480 builds).
RSS_BOUND_MB = {"daemon": 6.0, "worker": 4.0}
FD_BOUND = 5

pytestmark = pytest.mark.slow


def tiny_program() -> TestProgram:
    return TestProgram(
        targets=TargetList(positions_mm=[20.0, 40.0]), runs=2, sequence="linear",
        motion=Motion(velocity_mm_s=50.0, acceleration_mm_s2=1000.0, jerk_mm_s3=50000.0),
        capture=DwellCapture(settle_s=0.05, dwell_s=0.2, samples=2),
    )


def usage(proc: psutil.Process) -> tuple[float, int]:
    return proc.memory_info().rss / 2**20, proc.num_fds()


async def test_back_to_back_jobs_with_viewers(tmp_path, port):
    cfg = base_config(tmp_path / "var", port, 2000.0)
    daemon = Process("daemon", cfg, tmp_path)
    worker = Process("worker", cfg, tmp_path, "--plots", "none", "--rescan", "2")
    endpoint = f"tcp/127.0.0.1:{port}"
    samples: dict[str, list[tuple[int, float, int]]] = {"daemon": [], "worker": []}
    viewers = []
    try:
        daemon.start()
        viewers += [await connect_when_up(endpoint, client=f"viewer{i}") for i in range(3)]
        worker.start()
        events = [await EventRecorder.open(v) for v in viewers[:2]]  # two run-event viewers
        telemetry = [viewers[2].axis_state(), viewers[2].samples(), viewers[2].log()]  # and a live-data one
        await wait_workers(viewers[0], True, worker, timeout=30)
        procs = {"daemon": psutil.Process(daemon.pid), "worker": psutil.Process(worker.pid)}
        t0 = time.monotonic()
        client = viewers[0]
        complete: set[str] = set()

        def artefacts_made(runs) -> int:
            for r in runs:
                if r not in complete and read_manifest(run_dir(cfg.data_dir, r)) is not None:
                    complete.add(r)
            return len(complete)

        job_ids = [await client.submit(IsoTestJob(program=tiny_program())) for _ in range(JOBS)]
        done = 0
        while done < JOBS:
            await asyncio.sleep(0.25)
            jobs = {j.job_id: j for j in await client.jobs()}
            states = [jobs[j].state for j in job_ids]
            assert not {"failed", "cancelled", "interrupted"} & set(states), [jobs[j] for j in job_ids if jobs[j].state != "done"][:2]
            done = states.count("done")
            made = artefacts_made([jobs[j].run_id for j in job_ids if jobs[j].state == "done"])
            samples["daemon"].append((done, *usage(procs["daemon"])))
            samples["worker"].append((made, *usage(procs["worker"])))
            assert time.monotonic() - t0 < 300, f"only {done} jobs done after 300 s"
        run_ids = [jobs[j].run_id for j in job_ids]
        # every run's artefacts, the worker keeping up in its own time
        deadline = time.monotonic() + 240
        while (made := artefacts_made(run_ids)) < JOBS:
            assert time.monotonic() < deadline, f"{JOBS - made} runs without artefacts"
            samples["worker"].append((made, *usage(procs["worker"])))
            await asyncio.sleep(0.5)
        samples["worker"].append((made, *usage(procs["worker"])))
        elapsed = time.monotonic() - t0

        for rec in events:
            await rec.wait(lambda rec=rec: len(rec.of(RunStop)) >= JOBS, timeout=30)
            stops = {s.run_id: s for s in rec.of(RunStop)}
            assert all(stops[r].status == "ok" and stops[r].points == 8 for r in run_ids)
            assert len(rec.of(PointCaptured)) == JOBS * 8
        for r in run_ids[:: JOBS // 10]:  # the journal agrees with what the viewers saw (a sample of runs)
            replay = await client.points(r)
            assert replay.points == events[0].points(r) == events[1].points(r)
            d = run_dir(cfg.data_dir, r)
            assert (d / "report.pdf").stat().st_size > 10_000
        states, batches, logs = (len(s.pending()) + s.dropped for s in telemetry)
        # the live-data viewer was served throughout: axis states at their 20 Hz, sample batches at
        # least one per 4 s on average (a batch carries every sample due at the publisher's wake-up,
        # so at a high time scale they are few and large — issue 16)
        assert states > 100 and batches >= elapsed / 4, (states, batches, logs, elapsed)

        report = []
        for name, rows in samples.items():
            trail = {row[0] // 20: row for row in rows}
            print(f"\n{name} (jobs done / artefact sets made, RSS MB, fds): " + " ".join(f"{r[0]}:{r[1]:.0f}/{r[2]}" for r in trail.values()))
            warm = next(row for row in rows if row[0] >= WARM_UP)
            end = rows[-1]
            grow_mb, grow_fd = end[1] - warm[1], end[2] - warm[2]
            peak = max(row[1] for row in rows)
            report.append(f"{name}: RSS {warm[1]:.1f} -> {end[1]:.1f} MB (peak {peak:.1f}), fds {warm[2]} -> {end[2]}")
            assert grow_mb <= RSS_BOUND_MB[name], report[-1]
            assert grow_fd <= FD_BOUND, report[-1]
        print(f"\nsoak: {JOBS} jobs + artefacts in {elapsed:.1f} s; " + "; ".join(report))
    finally:
        for v in viewers:
            await v.close()
        worker.stop()
        daemon.stop()
    assert "Traceback" not in daemon.log(), daemon.log()[-3000:]
    assert "Traceback" not in worker.log(), worker.log()[-3000:]
