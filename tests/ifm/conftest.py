"""Fixtures for the interferometer driver tests: the labelled FAKE of siosifm, loaded by path.

(The suite runs in importlib mode, so test modules cannot import siblings by name.)
"""

from __future__ import annotations

import importlib.util
from pathlib import Path
from types import ModuleType

import pytest


def _load(name: str) -> ModuleType:
    path = Path(__file__).with_name(f"{name}.py")
    spec = importlib.util.spec_from_file_location(f"axiscal_tests_ifm_{name}", path)
    assert spec and spec.loader
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="session")
def fake_siosifm() -> ModuleType:
    """The module holding FakeSiosifmLibrary — a FAKE of the vendor library, not the real one."""
    return _load("fake_siosifm")
