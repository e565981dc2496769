"""Job requests and the replies of the job queryables (submit, status, control, listing)."""

from __future__ import annotations

from typing import Literal

import msgspec

from .common import SCHEMA_VERSION, Base, FieldError
from .program import Motion, TestProgram


class IsoTestJob(Base, kw_only=True, tag="iso230-2", tag_field="kind"):
    """Run an ISO 230-2 positioning test and evaluate it."""

    program: TestProgram = msgspec.field(default_factory=TestProgram)


class HomeJob(Base, kw_only=True, tag="home", tag_field="kind"):
    """Enable and home the axis (runs the controller's homing routine)."""

    axis: str = "X"


class MoveJob(Base, kw_only=True, tag="move", tag_field="kind"):
    """Absolute move of one axis (checked against the soft limits first)."""

    axis: str = "X"
    position_mm: float
    motion: Motion | None = None


class ZeroJob(Base, kw_only=True, tag="zero-interferometer", tag_field="kind"):
    """Zero the interferometer at the axis' current position."""

    axis: str = "X"


class CompensationTable(Base, kw_only=True):
    """A 1D error map: correction (mm) to add to the command at each position (mm)."""

    positions_mm: list[float]
    corrections_mm: list[float]


class ApplyCompensationJob(Base, kw_only=True, tag="apply-compensation", tag_field="kind"):
    """Upload a 1D error map to the controller and switch it on (or off with ``enable=False``).

    The table comes inline, or from a finished run's compensation file (``from_run``).
    """

    axis: str = "X"
    table: CompensationTable | None = None
    from_run: str | None = None
    enable: bool = True


Job = IsoTestJob | HomeJob | MoveJob | ZeroJob | ApplyCompensationJob

JobKind = Literal["iso230-2", "home", "move", "zero-interferometer", "apply-compensation"]


class JobRequest(Base, kw_only=True):
    """What a client puts on ``jobs/submit`` (MessagePack or JSON)."""

    job: Job
    client: str = ""
    version: int = SCHEMA_VERSION


class Accepted(Base, kw_only=True, tag="accepted", tag_field="kind"):
    job_id: str
    position: int = 0  # place in the queue, 0 = runs next
    version: int = SCHEMA_VERSION


class Rejected(Base, kw_only=True, tag="rejected", tag_field="kind"):
    errors: list[FieldError]
    version: int = SCHEMA_VERSION


SubmitReply = Accepted | Rejected

JobState = Literal["queued", "running", "paused", "done", "failed", "cancelled", "interrupted"]


class JobInfo(Base, kw_only=True, tag="job", tag_field="kind"):
    """Status of one job (reply of ``jobs/<job>``)."""

    job_id: str
    job: Job
    state: JobState
    submitted_at: float
    started_at: float | None = None
    finished_at: float | None = None
    run_id: str | None = None
    reason: str = ""
    points_done: int = 0
    points_total: int = 0
    client: str = ""
    version: int = SCHEMA_VERSION


class JobList(Base, kw_only=True, tag="jobs", tag_field="kind"):
    """Reply of ``jobs``: every job the daemon knows, oldest first."""

    jobs: list[JobInfo]
    version: int = SCHEMA_VERSION


class ControlReply(Base, kw_only=True, tag="control", tag_field="kind"):
    """Reply of ``jobs/<job>/cancel|pause|resume``."""

    job_id: str
    action: Literal["cancel", "pause", "resume"]
    ok: bool
    state: JobState | None = None
    reason: str = ""
    version: int = SCHEMA_VERSION
