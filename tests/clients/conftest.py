"""Client test fixtures: a simulated cell on a free loopback port (in-process or subprocesses)."""

from __future__ import annotations

import pytest

from .cellfix import CellProcesses, InProcessCell


@pytest.fixture
async def cell(tmp_path, port):
    async with InProcessCell(tmp_path, port) as c:
        yield c


@pytest.fixture
def cell_processes(tmp_path, port):
    made: list[CellProcesses] = []

    def make(time_scale: float = 2000.0) -> CellProcesses:
        c = CellProcesses(tmp_path, port, time_scale)
        made.append(c)
        return c

    yield make
    for c in made:
        c.stop()
