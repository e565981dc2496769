"""Durable job records: sqlite in the data directory, one row per job, written through.

The queue keeps the live :class:`JobInfo` objects in memory (status queries never touch
the disk) and writes every change through to sqlite (WAL, synchronous=FULL), so queued
jobs and the state of the running one survive a crash or a restart.
"""

from __future__ import annotations

import os
import sqlite3
import threading
from pathlib import Path

import msgspec

from axiscal.schemas import JobInfo, JobRequest, decode, encode

_SCHEMA = """
CREATE TABLE IF NOT EXISTS jobs (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    job_id TEXT UNIQUE NOT NULL,
    request BLOB NOT NULL,
    info BLOB NOT NULL,
    resume INTEGER NOT NULL DEFAULT 0
)
"""


class JobStore:
    """sqlite-backed job table. Safe to use from the loop thread and worker threads."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._lock = threading.Lock()
        self._db = sqlite3.connect(self.path, check_same_thread=False, isolation_level=None)
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")
        self._db.execute(_SCHEMA)

    def add(self, request: JobRequest, info: JobInfo) -> None:
        with self._lock:
            self._db.execute("INSERT INTO jobs (job_id, request, info) VALUES (?, ?, ?)", (info.job_id, encode(request), encode(info)))

    def update(self, info: JobInfo, *, resume: bool | None = None) -> None:
        with self._lock:
            if resume is None:
                self._db.execute("UPDATE jobs SET info = ? WHERE job_id = ?", (encode(info), info.job_id))
            else:
                self._db.execute("UPDATE jobs SET info = ?, resume = ? WHERE job_id = ?", (encode(info), int(resume), info.job_id))

    def load(self) -> list[tuple[JobRequest, JobInfo, bool]]:
        """Every job, oldest first: (request, info, resume-flag)."""
        with self._lock:
            rows = self._db.execute("SELECT request, info, resume FROM jobs ORDER BY seq").fetchall()
        out = []
        for req, info, resume in rows:
            try:
                out.append((decode(req, JobRequest, "msgpack"), decode(info, JobInfo, "msgpack"), bool(resume)))
            except (ValueError, msgspec.DecodeError):  # a row from an incompatible version: skip it
                continue
        return out

    def close(self) -> None:
        with self._lock:
            self._db.close()
