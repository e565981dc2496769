"""Daemon test fixtures: a simulated cell on loopback and a daemon subprocess launcher."""

from __future__ import annotations

import gc
import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

from daemon_helpers import DaemonProcess, running_cell  # noqa: E402


@pytest.fixture
async def cell(tmp_path, port):
    """An in-process daemon on the simulator at 1000×: (daemon, sim cell, client)."""
    async with running_cell(tmp_path, port) as got:
        yield got


@pytest.fixture
def daemon_process(tmp_path, port):
    procs: list[DaemonProcess] = []

    def make(time_scale: float = 1000.0) -> DaemonProcess:
        p = DaemonProcess(tmp_path, port, time_scale)
        procs.append(p)
        return p

    yield make
    for p in procs:
        p.kill()


@pytest.fixture(autouse=True)
def _collect_garbage():
    """Run finalizers (Zenoh handles, closed loops' leftovers) here rather than at a random later
    moment: CPython 3.11.7 can raise 'AST constructor recursion depth mismatch' when a GC-run
    finalizer fires in the middle of ast.parse (gh-106905), e.g. when pytest rewrites a module
    it imports late."""
    yield
    gc.collect()
