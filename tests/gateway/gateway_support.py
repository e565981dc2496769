"""Shared by the gateway tests: tokens, a small job, an SSE reader."""

from __future__ import annotations

import asyncio
import json
import time

import aiohttp

OPERATOR = "op-token-0123456789abcdef"
VIEWER = "viewer-token-0123456789abcdef"
SERVICE = "service-token-0123456789abcdef"


def quick_job(**program) -> dict:
    """A bare job (as a VBScript MMI would post it): 3 targets, 2 runs, linear, short dwell."""
    prog = {
        "axis": "X",
        "runs": 2,
        "sequence": "linear",
        "targets": {"kind": "list", "positions_mm": [20.0, 60.0, 100.0]},
        "capture": {"kind": "dwell", "settle_s": 0.2, "dwell_s": 1.0, "samples": 5},
    }
    prog.update(program)
    return {"kind": "iso230-2", "program": prog}


class SseReader:
    """Reads an SSE response into (event, data, id) tuples, parsing the wire format by hand."""

    def __init__(self, resp: aiohttp.ClientResponse):
        self.resp = resp
        self.events: list[tuple[str, object, str | None]] = []
        self.comments: list[str] = []
        self._buf = b""

    async def _next_block(self) -> bytes:
        while b"\n\n" not in self._buf:
            chunk = await self.resp.content.readany()
            if not chunk:
                raise EOFError("event stream ended")
            self._buf += chunk
        block, self._buf = self._buf.split(b"\n\n", 1)
        return block

    async def next(self) -> tuple[str, object, str | None] | None:
        block = await self._next_block()
        event, data, ev_id = "message", [], None
        for line in block.decode().split("\n"):
            if line.startswith(":"):
                self.comments.append(line[1:].strip())
            elif line.startswith("event:"):
                event = line[6:].strip()
            elif line.startswith("data:"):
                data.append(line[5:].lstrip())
            elif line.startswith("id:"):
                ev_id = line[3:].strip()
        if not data:
            return None
        item = (event, json.loads("\n".join(data)), ev_id)
        self.events.append(item)
        return item

    async def until(self, pred, timeout: float = 30.0) -> list:
        deadline = time.monotonic() + timeout
        while not any(pred(e) for e in self.events):
            left = deadline - time.monotonic()
            if left <= 0:
                kinds = sorted({e[0] for e in self.events})
                raise AssertionError(f"timed out; saw {len(self.events)} events of kinds {kinds}")
            try:
                await asyncio.wait_for(self.next(), left)
            except TimeoutError:
                pass
        return self.events

    async def read_for(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while (left := deadline - time.monotonic()) > 0:
            try:
                await asyncio.wait_for(self.next(), left)
            except TimeoutError:
                pass

    def of(self, kind: str) -> list:
        return [d for e, d, _ in self.events if e == kind]
