"""The evaluation engine runs offline: importing it pulls in no bus, daemon or driver code."""

from __future__ import annotations

import json
import subprocess
import sys

CODE = """
import json, sys
import axiscal.evaluation
from axiscal.evaluation import analyze, evaluate, read_legacy, write_outputs
print(json.dumps(sorted(sys.modules)))
"""


def test_no_bus_or_driver_imports() -> None:
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, check=True, timeout=60)
    mods = json.loads(out.stdout)
    forbidden = [m for m in mods if m.split(".")[0] == "zenoh" or m.startswith(("axiscal.daemon", "axiscal.clients"))]
    assert forbidden == []
    # heavy libraries load only when a file needs them (fast CLI start)
    assert not any(m.split(".")[0] in ("polars", "matplotlib", "pyarrow") for m in mods)
