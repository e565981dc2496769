"""Fault-injection fixtures: the harness module is imported by name from this folder."""

from __future__ import annotations

import os
import sys

import pytest

sys.path.insert(0, os.path.dirname(__file__))

from fault_harness import BACKENDS  # noqa: E402


@pytest.fixture(params=BACKENDS)
def backend_kind(request) -> str:
    """Each scenario on the simulator drivers and on the ACS + attocube emulators."""
    return request.param
