"""``axiscal daemon`` with call counters, for ``bench_peer_bluesky.py --counts`` (issue 16 goal 1).

Run as ``python benchmarks/_daemon_counts.py daemon --config …``: it wraps, before the daemon
imports them, the calls a captured point is made of, then starts the CLI as the ``axiscal``
script does. On SIGUSR1 it writes the counts so far as JSON to ``$AXISCAL_BENCH_COUNTS``
(the benchmark snapshots before and after its runs and divides the difference by the
points). Counted: fsyncs (``os.fsync``/``os.fdatasync``, with the wall time inside),
event-loop iterations (``BaseEventLoop._run_once``, each one epoll wait), hops to a worker
thread (``run_in_executor``), Zenoh puts (every put of ``bus.session``: ``Bus.put``,
``Pub.put``, ``Pub.put_payload``), MessagePack encodes (``schemas.encode``, the one encode
function; msgspec's own Encoder objects of the bus replies are not counted), simulator
calls (every method of ``SimAxis``, ``SimInterferometer``, ``SimEnvironment``) and SQLite
statements (the job store's, by a trace callback). Wrapping costs time: read the counts,
not the times, of such a run.
"""

from __future__ import annotations

import collections
import functools
import json
import os
import signal
import sqlite3
import sys
import time

COUNTS: collections.Counter = collections.Counter()
SECONDS: collections.Counter = collections.Counter()


def _wrap(owner, name: str, key: str, timed: bool = False) -> None:
    f = getattr(owner, name)

    @functools.wraps(f)
    def counted(*a, **k):
        COUNTS[key] += 1
        if not timed:
            return f(*a, **k)
        t0 = time.perf_counter()
        try:
            return f(*a, **k)
        finally:
            SECONDS[key] += time.perf_counter() - t0

    setattr(owner, name, counted)


def install() -> None:
    import asyncio.base_events as be

    _wrap(os, "fsync", "fsync", timed=True)
    _wrap(os, "fdatasync", "fsync", timed=True)
    _wrap(be.BaseEventLoop, "_run_once", "event-loop iterations")
    _wrap(be.BaseEventLoop, "run_in_executor", "hops to a worker thread")
    connect = sqlite3.connect

    def traced(*a, **k):
        db = connect(*a, **k)
        db.set_trace_callback(lambda stmt: COUNTS.update([f"SQLite {stmt.split(None, 1)[0].upper()}"]))
        return db

    sqlite3.connect = traced
    import axiscal.schemas as schemas
    import axiscal.schemas.codec as codec

    _wrap(codec, "encode", "MessagePack encodes (schemas.encode)")
    schemas.encode = codec.encode  # before any module imports it by name
    import axiscal.bus.session as session

    session.encode = codec.encode
    for cls, name in ((session.Bus, "put"), (session.Pub, "put"), (session.Pub, "put_payload")):
        _wrap(cls, name, "Zenoh puts")
    from axiscal.daemon.sim import axis, environment, interferometer

    for cls in (axis.SimAxis, interferometer.SimInterferometer, environment.SimEnvironment):
        for name, v in list(vars(cls).items()):
            if callable(v) and not name.startswith("__"):
                _wrap(cls, name, f"simulator method calls ({cls.__name__}, its own internal calls too)")


def _dump(*_) -> None:
    with open(os.environ["AXISCAL_BENCH_COUNTS"], "w", encoding="utf-8") as f:
        json.dump({"counts": dict(COUNTS), "seconds": dict(SECONDS)}, f)


if __name__ == "__main__":
    install()
    signal.signal(signal.SIGUSR1, _dump)
    from axiscal.clients.cli import main

    sys.argv = ["axiscal", *sys.argv[1:]]
    main()
