"""Time for the cell goes through a clock, so a simulated run can go faster than real time.

``ScaledClock(scale)`` runs ``scale`` simulated seconds per real second: a 20-minute test
at scale 100 takes 12 s. Real hardware always runs on :class:`WallClock`.
Times are seconds since the epoch (``now``); ``sleep`` takes simulated seconds.
"""

from __future__ import annotations

import asyncio
import time
from typing import Protocol


class Clock(Protocol):
    scale: float

    def now(self) -> float:
        """Current (simulated) time, seconds since the epoch."""
        ...

    async def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` of this clock's time."""
        ...


class WallClock:
    scale = 1.0

    def now(self) -> float:
        return time.time()

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(0.0, seconds))


class ScaledClock:
    """Simulated time = start + scale × real elapsed time (monotonic, never jumps)."""

    def __init__(self, scale: float = 1.0, start: float | None = None):
        if not scale > 0:
            raise ValueError(f"time scale must be positive, got {scale}")
        self.scale = float(scale)
        self._t0_real = time.monotonic()
        self._t0_sim = time.time() if start is None else float(start)

    def now(self) -> float:
        return self._t0_sim + (time.monotonic() - self._t0_real) * self.scale

    def real_seconds(self, sim_seconds: float) -> float:
        return sim_seconds / self.scale

    async def sleep(self, seconds: float) -> None:
        await asyncio.sleep(max(0.0, seconds) / self.scale)
