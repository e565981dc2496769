"""The plots of an artefact set drawn side by side by a few pre-started processes (issue 16 goal 3).

Threads cannot overlap them: matplotlib draws one figure at a time per process
(``Figure.draw`` takes one lock shared by every renderer, matplotlib PR #26302), and
its drawing is Python under the GIL. Processes can: each plot is one task,
:func:`axiscal.evaluation.plots.render_plots` for one kind, writing its PNG straight into
the run directory; the analysis travels pickled (~18 kB for the seed's run).

The pool is started once per process (:func:`start`, the worker's warm-up with
``plot_processes`` > 0) with the ``forkserver`` method — never ``fork`` of a process whose
Zenoh threads run — and its processes import matplotlib and draw a figure before the first
run needs them. Without a pool (``axiscal report``, in-process test workers) the plots are
drawn here one after the other; a pool that broke (a child killed) is dropped and the plots
are drawn here. Either way the same files: the plots are deterministic.

:func:`start_plots` submits them and returns at once (:class:`PendingPlots`: which plots
will exist, known before any is drawn), so ``build_artefacts`` writes the results, the
data files and the HTML while the pool draws, and waits only before the PDF; a PDF
renderer that asks for each image as it lays it out can take :meth:`PendingPlots.png`
instead, and then the plots are drawn while it lays out the text (issue 16 goal 3).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import threading
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

from axiscal.evaluation.plots import PLOT_FILES, plots_with_data, render_plots

log = logging.getLogger(__name__)

_lock = threading.Lock()
_pool: ProcessPoolExecutor | None = None
_users = 0


def _warm(owner: int) -> None:
    """In each pool process, once: matplotlib warmed (no WeasyPrint there), and a watch on
    the owner — a pool process outlives a SIGKILLed worker otherwise, blocked on its queue."""
    from axiscal.evaluation.plots import warm_up

    def watch() -> None:
        while True:
            time.sleep(0.5)
            try:
                os.kill(owner, 0)
            except ProcessLookupError:
                os._exit(0)
            except PermissionError:  # pragma: no cover - the pid was reused by another user's process
                os._exit(0)

    threading.Thread(target=watch, name="plot-process owner watch", daemon=True).start()
    warm_up()


def _ready() -> int:
    return os.getpid()


def start(processes: int) -> bool:
    """Start the pool (``processes`` > 0) or join the one running; True when there is one.
    Each :func:`start` is paired with a :func:`stop`; the last stop shuts the pool down."""
    global _pool, _users
    if processes <= 0:
        return False
    with _lock:
        if _pool is None:
            ctx = multiprocessing.get_context("forkserver")
            ctx.set_forkserver_preload(["axiscal.evaluation.plots"])  # not __main__: a script is no module to re-run
            _pool = ProcessPoolExecutor(max_workers=processes, mp_context=ctx, initializer=_warm,
                                        initargs=(os.getpid(),))
            for f in [_pool.submit(_ready) for _ in range(processes)]:
                f.result()  # every process up and warm before the first run needs it
        _users += 1
        return True


def stop() -> None:
    global _pool, _users
    with _lock:
        _users = max(0, _users - 1)
        pool, _pool = (_pool, None) if _users == 0 else (None, _pool)
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)


def running() -> bool:
    return _pool is not None


def _drop(pool: ProcessPoolExecutor) -> None:
    global _pool, _users
    with _lock:
        if _pool is pool:
            _pool, _users = None, 0
    pool.shutdown(wait=False, cancel_futures=True)


class PendingPlots:
    """An artefact set's plots, being drawn by the pool processes while this process goes on
    (issue 16 goal 3: the plots off the certificate's critical path where a core is free).

    ``kinds``: the plots that will be drawn (the kinds with data, in the order asked), known
    before any is drawn; :meth:`wait`: kind → path once every file is written. Without a
    pool the plots are drawn here, in :meth:`wait`."""

    def __init__(self, analysis: Any, out_dir: str | os.PathLike[str], kinds: Sequence[str], *,
                 env: Mapping[str, Any] | None, t0: float | None) -> None:
        self._args = (analysis, out_dir)
        self._kw = {"env": env, "t0": t0}
        self.kinds = plots_with_data(analysis, kinds, env=env, t0=t0)
        self._pool = _pool if len(self.kinds) >= 2 else None
        self._futures: list[Future] = []
        self._made: dict[str, Path] | None = None
        if self._pool is not None:
            try:
                self._futures = [self._pool.submit(render_plots, analysis, out_dir, [k], **self._kw) for k in self.kinds]
            except Exception as exc:  # noqa: BLE001 - a pool shut down or broken: drawn here in wait()
                self._failed(exc)

    def _failed(self, exc: BaseException) -> None:
        log.warning("plot processes failed (%s: %s); drawing the plots in this process", type(exc).__name__, exc)
        if isinstance(exc, BrokenProcessPool) or (isinstance(exc, RuntimeError) and "shutdown" in str(exc)):
            _drop(self._pool)
        self._futures = []
        self._pool = None

    def png(self, name: str) -> bytes:
        """The bytes of the plot file ``name`` (``plot-<kind>.png``) once it is drawn — for a PDF
        renderer that asks for each image when it lays it out, so the plots are drawn meanwhile."""
        kind = next((k for k in self.kinds if PLOT_FILES[k] == name), None)
        if kind is None:
            raise FileNotFoundError(name)
        if self._made is None and self._futures:
            try:
                self._futures[self.kinds.index(kind)].result()
            except Exception:  # noqa: BLE001 - wait() logs it and draws them here
                self.wait()
        elif self._made is None:
            self.wait()
        return (Path(self._args[1]) / name).read_bytes()

    def wait(self) -> dict[str, Path]:
        if self._made is not None:
            return self._made
        made: dict[str, Path] | None = None
        if self._futures:
            try:
                made = {}
                for f in self._futures:
                    made.update(f.result())
            except Exception as exc:  # noqa: BLE001 - drawn here instead; a real error in the plots raises here again
                self._failed(exc)
                made = None
        if made is None:
            made = render_plots(*self._args, self.kinds, **self._kw)
        self._made = made
        return made


def start_plots(analysis: Any, out_dir: str | os.PathLike[str], kinds: Sequence[str], *,
                env: Mapping[str, Any] | None = None, t0: float | None = None) -> PendingPlots:
    """Start drawing ``kinds`` (one task per kind when a pool runs); :meth:`PendingPlots.wait` for the files."""
    return PendingPlots(analysis, out_dir, list(kinds), env=env, t0=t0)


def draw_plots(analysis: Any, out_dir: str | os.PathLike[str], kinds: Sequence[str], *,
               env: Mapping[str, Any] | None = None, t0: float | None = None) -> dict[str, Path]:
    """:func:`~axiscal.evaluation.plots.render_plots`, one kind per pool process when a pool
    runs; kind → path of the plots drawn, in the order of ``kinds`` (a kind without data is
    skipped, an unknown kind is a ValueError — as in ``render_plots``)."""
    return start_plots(analysis, out_dir, kinds, env=env, t0=t0).wait()


__all__ = ["PendingPlots", "draw_plots", "running", "start", "start_plots", "stop"]
