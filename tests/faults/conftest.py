"""Fault-injection fixtures: the harness module is imported by name from this folder."""

from __future__ import annotations

import os
import sys

import pytest

if os.path.dirname(__file__) not in sys.path:
    sys.path.append(os.path.dirname(__file__))  # appended: never shadow another folder's conftest/helpers

from fault_harness import BACKENDS  # noqa: E402


@pytest.fixture(params=BACKENDS)
def backend_kind(request) -> str:
    """Each scenario on the simulator drivers and on the ACS + attocube emulators."""
    return request.param
