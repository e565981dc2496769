"""One Zenoh session of a serving process (daemon, worker): publishers, queryables, tokens.

Zenoh calls back on its own threads; everything here hands the work to the asyncio loop
with ``call_soon_threadsafe`` and answers from there, so a query handler may await (a
journal read, a queue update) without holding a Zenoh thread, and a slow handler never
blocks another. Handlers must not await a run — they answer from state. Replies are
encoded as the query asked (:mod:`.encoding`).
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable
from typing import Any

import zenoh

from axiscal.schemas import encode

from .config import session_config
from .encoding import MSGPACK, encode_reply, wants_json
from .errors import BusError, zenoh_reason
from .rpc import Handler, QueryError, Request, read_request, reply_message

log = logging.getLogger("axiscal.bus.session")


class Bus:
    """One Zenoh session of the daemon or the worker. Open with :meth:`open`, close with :meth:`close`."""

    def __init__(self, session: zenoh.Session, loop: asyncio.AbstractEventLoop):
        self.session = session
        self.loop = loop
        self._entities: list[Any] = []
        self._tasks: set[asyncio.Task] = set()
        self._closed = False

    @classmethod
    def open(cls, config: zenoh.Config) -> "Bus":
        loop = asyncio.get_running_loop()
        try:
            session = zenoh.open(config)
        except zenoh.ZError as exc:
            raise BusError(zenoh_reason(exc)) from None
        return cls(session, loop)

    # ---- publishing -------------------------------------------------------------
    def publisher(self, key: str, *, reliable: bool = False) -> "Pub":
        """``reliable``: congestion control BLOCK + reliable transport (run events, logs)."""
        kw: dict[str, Any] = {"encoding": MSGPACK}
        if reliable:
            kw.update(congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE)
        pub = self.session.declare_publisher(key, **kw)
        self._entities.append(pub)
        return Pub(pub, key)

    def put(self, key: str, msg: Any, *, reliable: bool = False, sign: Callable[[bytes], str] | None = None) -> None:
        """``sign``: the attachment is the signature of the sample (schemas.provenance.event_bytes)."""
        if self._closed:
            return
        kw: dict[str, Any] = {"encoding": MSGPACK}
        if reliable:
            kw["congestion_control"] = zenoh.CongestionControl.BLOCK
        payload = encode(msg)
        if sign is not None:
            from axiscal.schemas.provenance import event_bytes

            kw["attachment"] = sign(event_bytes(key, payload)).encode()
        self.session.put(key, payload, **kw)

    # ---- presence ---------------------------------------------------------------
    def token(self, key: str) -> zenoh.LivelinessToken:
        tok = self.session.liveliness().declare_token(key)
        self._entities.append(tok)
        return tok

    # ---- queryables ---------------------------------------------------------------
    def queryable(self, key: str, handler: Handler) -> zenoh.Queryable:
        """Serve ``key`` with ``handler`` on the loop; its return value is the reply message.

        A handler that raises :class:`QueryError` replies an :class:`ErrorReply` with its
        field errors; any other exception replies a generic error and is logged in one
        line (its traceback at debug level) — the process keeps serving either way.
        """

        # a concrete key answers under its own name, so replies of several cells to one
        # wildcard query stay apart (Zenoh consolidates replies that share a key)
        own_key = None if "*" in key else key

        def on_query(query: zenoh.Query) -> None:
            try:
                req = read_request(query)
            except Exception:  # noqa: BLE001 - a query we cannot even read
                log.exception("unreadable query on %s", key)
                query.drop()
                return
            try:
                self.loop.call_soon_threadsafe(self._spawn, query, req, handler, own_key)
            except RuntimeError:  # loop closed: shutting down
                query.drop()

        q = self.session.declare_queryable(key, zenoh.handlers.Callback(on_query, lambda: None))
        self._entities.append(q)
        return q

    def _spawn(self, query: zenoh.Query, req: Request, handler: Handler, own_key: str | None = None) -> None:
        task = self.loop.create_task(self._answer(query, req, handler, own_key))
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    async def _answer(self, query: zenoh.Query, req: Request, handler: Handler, own_key: str | None = None) -> None:
        try:
            data, enc = encode_reply(await reply_message(handler, req), req.wants_json)
            if not self._closed:
                query.reply(own_key or query.key_expr, data, encoding=enc)
        except Exception:  # noqa: BLE001
            log.exception("could not reply to %s", req.key)
        finally:
            query.drop()

    # ---- lifecycle ------------------------------------------------------------------
    async def close(self) -> None:
        """Undeclare everything (the liveliness token disappears) and close the session."""
        if self._closed:
            return
        if self._tasks:
            await asyncio.wait(list(self._tasks), timeout=2.0)
        self._closed = True
        for ent in reversed(self._entities):
            try:
                ent.undeclare()
            except Exception:  # noqa: BLE001 - already gone
                pass
        self._entities.clear()
        try:
            self.session.close()
        except Exception:  # noqa: BLE001
            pass


class Pub:
    """A declared publisher that encodes messages as MessagePack."""

    __slots__ = ("_pub", "key")

    def __init__(self, pub: zenoh.Publisher, key: str):
        self._pub = pub
        self.key = key

    def put(self, msg: Any) -> None:
        self._pub.put(encode(msg))

    def put_payload(self, data: bytes) -> None:
        """A message already encoded as :meth:`put` would (``bus.samples.SampleArrays.payload``)."""
        self._pub.put(data)


# session_config, QueryError, Request, BusError and wants_json stay importable from here (the step-1 path)
__all__ = ["Bus", "BusError", "Pub", "QueryError", "Request", "session_config", "wants_json"]
