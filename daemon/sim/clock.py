"""A clock that only moves when told to: exact, repeatable simulated time for tests and replays."""

from __future__ import annotations

import asyncio


class ManualClock:
    """Simulated time that advances by :meth:`advance` (or by :meth:`sleep`, which advances it).

    ``sleep`` advances time itself instead of waiting, so code written against the
    :class:`~axiscal.daemon.clock.Clock` protocol runs as fast as the CPU allows and
    gives the same answer every time.
    """

    scale = float("inf")

    def __init__(self, start: float = 1_750_000_000.0):
        self._now = float(start)

    def now(self) -> float:
        return self._now

    def advance(self, seconds: float) -> None:
        if seconds < 0:
            raise ValueError("time does not run backwards")
        self._now += seconds

    def set(self, t: float) -> None:
        if t < self._now:
            raise ValueError("time does not run backwards")
        self._now = float(t)

    async def sleep(self, seconds: float) -> None:
        self._now += max(0.0, seconds)
        await asyncio.sleep(0)
