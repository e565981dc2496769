"""The analysis worker: turns every finished run into its artefacts, once, and serves them.

A separate process beside the acquisition daemon (a crash or a slow PDF never touches the
axis). This module assembles it and runs its lifecycle; each job has its own module:

* :mod:`.watch` — ``runs/*/events``: a ``RunStop`` queues the run;
* :mod:`.fetch` — the replay from the daemon (``runs/<run>/points``, ``runs/<run>/samples``)
  and its run listing, taken only from the cell's daemon session;
* :mod:`.provenance` — the signature and digest check, security events;
* :mod:`.pipeline` — the Parquet store (:mod:`.store`) and the artefacts
  (:func:`axiscal.evaluation.report.build_artefacts`, the pipeline of ``axiscal report``);
* :mod:`.serve` — ``runs/<run>/result`` and ``runs/<run>/artefacts/<name>`` queryables;
* :mod:`.claims` — one daemon per cell; :mod:`.retry` — the back-off of failed runs.

Besides the run-stop, every finished run the daemon's ``runs`` listing shows without a
complete artefact set (worker started late, restarted, an event lost) is queued: checked at
start, every ``rescan_s`` and whenever the daemon's token appears. Runs are built one at a
time, in a thread, so the event loop keeps answering queries meanwhile; a
:class:`ResultSummary` is published on ``runs/<run>/result`` after each.

The worker holds ``worker.lock`` in its data dir (:class:`~axiscal.store.lock.DataDirLock`):
one worker per data dir.
"""

from __future__ import annotations

import asyncio
import contextvars
import functools
import gc
import logging
import os
import time
from collections import deque
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import msgspec
import zenoh

from axiscal.bus.session import Bus, session_config
from axiscal.evaluation.report import warm_up
from axiscal.artefacts import plotpool
from axiscal.artefacts import read_manifest, software_version
from axiscal.schemas import Keys, ResultSummary
from axiscal.schemas.provenance import ProvenanceError
from axiscal.store.damage import first_line
from axiscal.store.journal import UnsafeRunPath, run_dir
from axiscal.bus.claims import Claimant
from axiscal.store.lock import DataDirLock

from . import pipeline, store
from .approval import CertificateDesk
from .claims import Claims
from .fetch import Fetch
from .provenance import Guard
from .retry import Backoff, Failure
from .serve import ArtefactServer
from .settings import WorkerSettings, session_mode
from .watch import RunWatch, on_loop

log = logging.getLogger("axiscal.worker")

#: how many run ids :attr:`Worker.built` keeps (the latest): a worker that runs for years must
#: not remember every run it built (issue 16 goal 4: memory flat per certificate)
RECENT_RUNS = 1000


def freeze_warm_heap() -> int:
    """Collect, then freeze what is alive (``gc.freeze``, Python 3.7+: "move them to a permanent
    generation and ignore them in all the future collections"); the number frozen. Called once,
    after the warm-up and before the first build, so no build's garbage is frozen with it: the
    ~160 000 objects of the imports, fonts and caches are never scanned again, and a full
    collection during a build (about one per certificate) costs its young objects only: the
    collector's CPU per certificate 0.35 → 0.20 s (benchmarks/NOTES.md, issue 16)."""
    gc.collect()
    gc.freeze()
    return gc.get_freeze_count()


def _build_executor() -> ThreadPoolExecutor:
    """One thread (made at its first task) for the worker's warm-up and builds."""
    return ThreadPoolExecutor(1, thread_name_prefix=BUILD_THREAD)


#: the name of the worker's build thread (logs, tests)
BUILD_THREAD = "axiscal-worker-build"


class Worker:
    def __init__(self, keys: Keys, data_dir: str | os.PathLike, settings: WorkerSettings | None = None):
        self.keys = keys
        self.data_dir = Path(data_dir)
        self.settings = s = settings or WorkerSettings()
        self.software_version = software_version()
        self.bus: Bus | None = None
        self.built: deque[str] = deque(maxlen=RECENT_RUNS)  # the latest run ids built by this process, in order (tests, logs)
        self.rescans = 0  # completed rescans (tests, logs)
        self.backoff = Backoff(s.rescan_s, s.backoff_max_s)
        self.guard = Guard(keys, f"worker {s.worker_id}", self.data_dir, s.known_cells, s.public_keys,
                           self._put, self._failed)
        self.claims = Claims(keys, self._put)
        self.watch = RunWatch(keys, self._on_stop)
        self.server = ArtefactServer(keys, self.data_dir)
        self.certificates = CertificateDesk(keys, self.data_dir, s.certificate, plots=s.plots, sw=self.software_version,
                                            busy=lambda: self._busy, published=self._publish, seal=s.seal)
        self.fetch: Fetch | None = None
        self._lock = DataDirLock(self.data_dir, "worker")
        self._queue: asyncio.Queue[str] = asyncio.Queue()
        self._queued: set[str] = set()
        self._token_sub: Any = None
        self._tasks: list[asyncio.Task] = []
        self._rescan_now = asyncio.Event()
        self._built_event = asyncio.Event()
        self._stopping = False
        self._plot_pool = False  # this worker holds a share of the plot processes (artefacts.plotpool)
        self._busy: str | None = None
        self._build_thread = _build_executor()  # the one thread that warms up and builds (_on_build_thread)

    # what tests and logs read
    @property
    def failures(self) -> dict[str, Failure]:
        return self.backoff.failures

    @property
    def contested(self) -> dict[str, list[Claimant]]:
        return self.claims.contested

    @property
    def security_events(self):
        return self.guard.events

    @property
    def trust(self):
        return self.guard.trust

    # ---- lifecycle ----------------------------------------------------------------------
    async def start(self) -> None:
        """Start, or raise :class:`~axiscal.store.lock.OwnerError` (another worker has the data
        dir), BusError, or what the PDF engine's warm-up raised (having let go of everything).

        The liveliness token ``worker/<id>/alive`` is declared before the warm-up (~1.5 s of
        WeasyPrint and matplotlib imports), so a restarted worker does not look absent
        meanwhile. That is safe: the queryables are declared first and answer from disk at
        once, and a run-stop that arrives during the warm-up is queued, built when it ends
        (the builder starts after it)."""
        s = self.settings
        self.data_dir.mkdir(parents=True, exist_ok=True)
        self._lock.acquire()
        try:
            self.bus = Bus.open(session_config(s.listen, s.connect, base_file=s.zenoh_config_file,
                                               mode=session_mode(s.zenoh_config_file)))
        except BaseException:
            self._lock.release()
            raise
        loop, sess, k = self.bus.loop, self.bus.session, self.keys
        self.fetch = Fetch(sess, k, self.guard)
        self.watch.declare(sess, loop)
        self._token_sub = sess.liveliness().declare_subscriber(k.daemon_alive(), on_loop(loop, self._on_daemon_token),
                                                               history=True)
        self.server.declare(self.bus)
        self.certificates.declare(self.bus)
        self.bus.token(k.worker_alive(s.worker_id))
        if s.warm_up or s.plot_processes:
            try:
                if s.warm_up:
                    await self._on_build_thread(warm_up)
                self._plot_pool = await asyncio.to_thread(plotpool.start, s.plot_processes)  # issue 16: plots side by side
            except BaseException:
                await self._leave()
                raise
        if s.gc_freeze:  # the builder is not running yet: nothing of a build is frozen
            log.debug("worker: %d objects frozen after the warm-up", freeze_warm_heap())
        self._tasks = [loop.create_task(self._builder(), name="worker builder"),
                       loop.create_task(self._rescanner(), name="worker rescan")]
        log.info("worker %s for cell %s up: data in %s, connected to %s", s.worker_id, k.cell, self.data_dir,
                 ", ".join(s.connect) or "nothing")

    async def stop(self, grace_s: float = 15.0) -> None:
        """Stop taking work, let a build in progress finish (up to ``grace_s``), leave the bus."""
        if self._stopping:
            return
        self._stopping = True
        builder, rest = (self._tasks[0], self._tasks[1:]) if self._tasks else (None, [])
        for t in rest:
            t.cancel()
        if builder is not None:
            if self._busy is not None:
                log.info("worker: finishing run %s before stopping", self._busy)
            try:
                await asyncio.wait_for(self._drain_current(), grace_s)
            except asyncio.TimeoutError:
                log.warning("worker: run %s not finished in %g s; it is redone at the next start", self._busy, grace_s)
            builder.cancel()
        await asyncio.gather(*self._tasks, return_exceptions=True)
        self._tasks = []
        await self._leave()
        log.info("worker %s stopped", self.settings.worker_id)

    async def _leave(self) -> None:
        """Undeclare everything, close the session, release the data dir."""
        if self._plot_pool:
            self._plot_pool = False
            await asyncio.to_thread(plotpool.stop)
        self._build_thread.shutdown(wait=False)  # a build still going (stop's grace ran out) ends on its own
        self._build_thread = _build_executor()  # its thread is made at the first call only
        self.watch.close()
        if self._token_sub is not None:
            try:
                self._token_sub.undeclare()
            except Exception:  # noqa: BLE001 - the session is going anyway
                pass
            self._token_sub = None
        if self.bus is not None:
            await self.bus.close()
        self._lock.release()

    async def _on_build_thread(self, fn, *args, **kwargs):
        """``fn(*args, **kwargs)`` on the worker's one build thread (as :func:`asyncio.to_thread`
        would, context included). One thread, not the loop's pool: glibc gives each new thread
        its own malloc arena, and a build that lands on another pool thread each time grows one
        arena after the other to its high-water mark — RSS rising in steps of several MB with
        the number of threads the pool has made (more under load, issue 16 goal 4)."""
        call = functools.partial(contextvars.copy_context().run, fn, *args, **kwargs)
        return await asyncio.get_running_loop().run_in_executor(self._build_thread, call)

    async def _drain_current(self) -> None:
        while self._busy is not None:
            await asyncio.sleep(0.05)

    async def wait_built(self, run_id: str, timeout: float = 30.0) -> dict[str, Any]:
        """Until ``run_id`` has a complete artefact set (for tests and the benchmark)."""
        deadline = time.monotonic() + timeout
        while True:
            doc = read_manifest(run_dir(self.data_dir, run_id))
            if doc is not None:
                return doc
            left = deadline - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"run {run_id} has no artefacts after {timeout:g} s")
            self._built_event.clear()
            try:
                await asyncio.wait_for(self._built_event.wait(), min(left, 0.5))
            except asyncio.TimeoutError:
                pass

    def _publish(self, run_id: str) -> None:
        """The run's summary again, after its certificate was re-rendered (approval, amendment)."""
        doc = read_manifest(run_dir(self.data_dir, run_id))
        if doc is not None:
            self._put(self.keys.run_result(run_id), msgspec.convert(doc["summary"], ResultSummary))

    def _put(self, key: str, msg: Any) -> None:
        if self.bus is not None:
            self.bus.put(key, msg, reliable=True)

    # ---- what queues a run ---------------------------------------------------------------
    def _on_daemon_token(self, sample) -> None:
        if sample.kind == zenoh.SampleKind.PUT:
            self._rescan_now.set()

    def _on_stop(self, run_id: str) -> None:
        self.backoff.clear(run_id)  # a new stop: try at once
        self.enqueue(run_id)

    def enqueue(self, run_id: str) -> None:
        if run_id in self._queued or self._stopping:
            return
        self._queued.add(run_id)
        self._queue.put_nowait(run_id)

    async def _rescanner(self) -> None:
        failed = 0
        while True:
            try:
                await self.rescan()
                failed = 0
            except asyncio.CancelledError:
                raise
            except Exception as exc:  # noqa: BLE001
                failed += 1
                log.warning("worker: rescan failed: %s: %s", type(exc).__name__, first_line(exc), exc_info=failed == 1)
            self.rescans += 1
            self._rescan_now.clear()
            try:
                await asyncio.wait_for(self._rescan_now.wait(), self.settings.rescan_s)
            except asyncio.TimeoutError:
                pass

    async def rescan(self) -> list[str]:
        """Queue every finished run of the daemon's listing that lacks a complete artefact set
        (and is not waiting out a back-off)."""
        assert self.fetch is not None
        await self.check_claims()
        if self.keys.cell in self.contested:
            return []
        listings = await self.fetch.listings()
        if not listings:
            return []
        todo = []
        now = time.monotonic()
        for info in (info for listing in listings for info in listing.runs):
            if info.state not in store.FINISHED or info.finished_at is None or info.run_id in self._queued:
                continue
            if self.backoff.waiting(info.run_id, now):
                continue
            if not store.built_for_listing(run_dir(self.data_dir, info.run_id), info):
                todo.append(info.run_id)
                self.enqueue(info.run_id)
        if todo:
            log.info("worker: catching up on %d run(s): %s", len(todo), ", ".join(todo))
        return todo

    async def check_claims(self) -> dict[str, list[Claimant]]:
        """Ask which daemons claim the worker's cell(s); a cell claimed twice is not worked on."""
        assert self.bus is not None
        return await self.claims.check(self.bus.session)

    # ---- building ------------------------------------------------------------------------
    async def _builder(self) -> None:
        while True:
            run_id = await self._queue.get()
            self._busy = run_id
            try:
                await self._process(run_id)
            except asyncio.CancelledError:
                raise
            except OSError as exc:  # a full or read-only disk: one line, tried again later
                self._failed(run_id, f"{exc.strerror or first_line(exc)}{f' ({exc.filename})' if exc.filename else ''}")
            except Exception as exc:  # noqa: BLE001 - one bad run must not stop the worker
                self._failed(run_id, f"{type(exc).__name__}: {first_line(exc)}", traceback=True)
            finally:
                self._busy = None
                self._queued.discard(run_id)

    def _failed(self, run_id: str, reason: str, *, traceback: bool = False) -> None:
        """Back off before ``run_id`` is tried again (:mod:`.retry`); one log line a time
        (the traceback of an unexpected error once, at its first failure)."""
        f = self.backoff.failed(run_id, reason)
        log.warning("worker: run %s not built (attempt %d): %s; trying again in %.3g s", run_id, f.count, reason,
                    self.backoff.delay(f.count), exc_info=traceback and f.count == 1)

    async def _process(self, run_id: str) -> None:
        assert self.fetch is not None
        await self.check_claims()
        if self.keys.cell in self.contested:
            return  # said so when it began; rescans bring the run back once one daemon is left
        daemons = await self.fetch.daemon_sessions()
        if not daemons:
            self._failed(run_id, f"no daemon session token on {self.keys.daemon_session()}")
            return
        got = await self.fetch.points(run_id, daemons)
        if got is None or got[0].start is None:
            self._failed(run_id, "no replay from the daemon")
            return
        replay, zid = got
        if replay.start.cell in self.contested:
            return
        if replay.stop is None:
            return  # still running (or resumed): its RunStop brings it back
        cell = daemons[zid]
        sessions = len([z for z, c in daemons.items() if c == cell])
        if replay.start.cell != cell or sessions != 1:
            self.guard.refuse(run_id, "ambiguous-daemon", f"run {run_id}: cell {cell} is claimed by {sessions} daemon "
                              f"sessions, or the run names cell {replay.start.cell!r}; not evaluated", zid)
            return
        try:
            d = run_dir(self.data_dir, run_id, replay.start.cell)
        except UnsafeRunPath as exc:
            log.error("worker: run %s refused: %s", run_id, exc)
            return
        if store.built_for_stop(d, replay.stop):
            return
        samples = await self.fetch.samples(run_id, zid, cell)
        if samples is None:
            self._failed(run_id, "no samples replay from the daemon")
            return
        try:
            verified = self.guard.verify(cell, replay, samples)
        except ProvenanceError as exc:
            self.guard.refuse(run_id, exc.what, f"{exc}; not evaluated", zid)
            return
        t0 = time.monotonic()
        result = await self._on_build_thread(pipeline.build_run, d, replay, samples, plots=self.settings.plots,
                                             sw=self.software_version, verification=verified.statement(),
                                             certificates=self.certificates)
        self.backoff.clear(run_id)
        if result.error:
            log.warning("worker: run %s (%s, %d point(s)) not evaluated: %s; marked, not retried", run_id,
                        replay.stop.status, len(replay.points), result.error)
        else:
            log.info("worker: run %s: %d artefacts in %.2f s", run_id, len(result.names), time.monotonic() - t0)
        self.built.append(run_id)
        self._built_event.set()
        summary = msgspec.convert(result.manifest["summary"], ResultSummary)
        self._put(self.keys.run_result(summary.run_id), summary)
