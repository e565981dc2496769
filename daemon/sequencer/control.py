"""What a client can ask of a running job: pause, resume, cancel — as flags the runner checks.

Pause takes effect before the runner's next move (the axis is standing still, so the
approach direction of the next capture is unchanged); cancel cancels the runner's task,
which halts the axis at once. ``stop_reason`` tells the runner *why* it was cancelled:
``"cancel"`` (a client: the run ends ``aborted``) or ``"shutdown"`` (the daemon is
stopping: the run ends ``interrupted`` and can be resumed).
"""

from __future__ import annotations

import asyncio
from typing import Literal


class RunControl:
    def __init__(self) -> None:
        self.pause_requested = False
        self.pause_reason = ""
        self.paused = False
        self.resume_reason = ""
        self.stop_reason: Literal["cancel", "shutdown"] | None = None
        self.stopping = False  # the job caught the cancel and is cleaning up: do not cancel it again
        self._resume = asyncio.Event()

    def request_pause(self, reason: str = "paused by a client") -> None:
        self.pause_requested = True
        self.pause_reason = reason
        self._resume.clear()

    def request_resume(self, reason: str = "resumed by a client") -> None:
        self.pause_requested = False
        self.resume_reason = reason
        self._resume.set()

    async def wait_resumed(self, timeout: float | None = None) -> bool:
        """True once a resume was requested (clears the request); False after ``timeout`` s (real)."""
        try:
            await asyncio.wait_for(self._resume.wait(), timeout)
        except asyncio.TimeoutError:
            return False
        self._resume.clear()
        return True
