"""Two asyncio helpers the daemon needs to stop things reliably on Python 3.11."""

from __future__ import annotations

import asyncio
import time
from collections.abc import Awaitable, Callable
from typing import TypeVar

T = TypeVar("T")


async def cancel_all(tasks: list[asyncio.Task], timeout: float = 10.0, acknowledged: Callable[[asyncio.Task], bool] = lambda t: False) -> None:
    """Cancel until done. Python 3.11's ``wait_for`` can swallow a cancel that races with its
    inner call finishing, so one ``cancel()`` is not always enough; a task that has
    ``acknowledged`` the cancel (it is cleaning up) is not cancelled again."""
    deadline = time.monotonic() + timeout
    pending = [t for t in tasks if not t.done()]
    first = True
    while pending and time.monotonic() < deadline:
        for t in pending:
            if first or not acknowledged(t):
                t.cancel()
        first = False
        await asyncio.wait(pending, timeout=0.2)
        pending = [t for t in pending if not t.done()]
    for t in tasks:
        if t.done() and not t.cancelled():
            t.exception()  # retrieved, so asyncio does not log it as never retrieved


async def uncancellable(aw: Awaitable[T]) -> T:
    """Run cleanup to its end even if the caller is cancelled meanwhile (the cancel is dropped)."""
    task = asyncio.ensure_future(aw)
    while True:
        try:
            return await asyncio.shield(task)
        except asyncio.CancelledError:
            if task.done():
                return task.result()
