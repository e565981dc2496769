"""Fuzz fixtures: one fuzz cell per module (daemon + gateway on a background loop)."""

from __future__ import annotations

import os
import socket
import sys

import pytest

if os.path.dirname(__file__) not in sys.path:
    sys.path.append(os.path.dirname(__file__))  # appended: never shadow another folder's conftest/helpers

from fuzz_cell import FuzzCell  # noqa: E402


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def fuzz_cell(tmp_path_factory):
    cell = FuzzCell(tmp_path_factory.mktemp("fuzz"), _free_port(), _free_port())
    cell.start()
    yield cell
    cell.stop()
