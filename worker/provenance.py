"""Whose data the worker evaluates (:mod:`axiscal.schemas.provenance`, docs/threat-model.md).

The run-stop's signature is checked against the cell's configured key, else the key first
seen (remembered in ``<data-dir>/known_cells.json``), and the start, points, samples and
environment against its digests. Data that fails, a reply from a Zenoh session that is not
the cell's daemon, or two daemons answering for one cell are not evaluated: a
:class:`SecurityEvent` goes to ``<prefix>/<cell>/security`` and the log — once per run and
reason, not at every rescan — and the run waits out the back-off like any failure.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from collections.abc import Callable
from pathlib import Path

from axiscal.schemas import Keys, PointReplay, SampleReplay, SecurityEvent, TrustStore
from axiscal.schemas.provenance import KNOWN_CELLS, Verified

log = logging.getLogger("axiscal.worker")


class Guard:
    """The worker's trust store and its security reporting.

    ``publish(key, event)`` puts an event on the bus; ``failed(run_id, reason)`` starts the
    run's back-off."""

    def __init__(self, keys: Keys, by: str, data_dir: Path, known_cells: str | None, pinned: dict[str, str],
                 publish: Callable[[str, SecurityEvent], None], failed: Callable[[str, str], None]):
        self.keys = keys
        self.by = by
        self.trust = TrustStore(known_cells or data_dir / KNOWN_CELLS,
                                {f"{keys.prefix}/{c}": k for c, k in pinned.items()})
        self.events: deque[SecurityEvent] = deque(maxlen=1000)  # the latest, as published (tests, logs); bounded
        self._publish = publish
        self._failed = failed
        self._refused: dict[str, str] = {}  # run id → reason already reported (one event per run and reason)
        self._foreign: set[tuple[str, str]] = set()  # (run id, reason) of foreign replies already reported

    def verify(self, cell: str, replay: PointReplay, samples: SampleReplay) -> Verified:
        """The daemon's signature and digests over everything the store is made of, or
        :class:`~axiscal.schemas.provenance.ProvenanceError`."""
        verified = self.trust.verify(f"{self.keys.prefix}/{cell}", replay.start, replay.stop, points=replay.points,
                                     windows=samples.windows, env=list(samples.env))
        self._refused.pop(replay.run_id, None)
        return verified

    def refuse(self, run_id: str, what: str, reason: str, replier: str = "") -> None:
        """Not evaluated: one security event per run and reason; retried with the back-off."""
        if self._refused.get(run_id) != reason:
            self._refused[run_id] = reason
            self.report(what, reason, run_id, replier)
        self._failed(run_id, f"refused ({what})")

    def foreign(self, run_id: str, key: str, replier: str) -> None:
        """A reply on ``key`` from a session that is not the cell's daemon: dropped, said once."""
        reason = f"a reply on {key} from Zenoh session {replier or '(unknown)'}, which is not the cell's daemon, was dropped"
        if (run_id, reason) not in self._foreign:
            self._foreign.add((run_id, reason))
            self.report("foreign-replier", reason, run_id, replier)

    def report(self, what: str, reason: str, run_id: str = "", replier: str = "") -> None:
        cell = self.keys.cell  # a fleet worker's ('*') event names no cell; the log has the run id
        ev = SecurityEvent(time=time.time(), cell=cell, by=self.by, what=what, reason=reason, run_id=run_id,
                           replier=replier)
        self.events.append(ev)
        log.error("security: %s: %s", what, reason, extra={"run_id": run_id} if run_id else None)
        if cell != "*":
            self._publish(Keys(cell, self.keys.prefix).security(), ev)
