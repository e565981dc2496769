"""``axiscal analyze`` imports only what its input needs (issue 16 goal 5: start-up is most of
its time on a million rows): one fresh interpreter per input kind, its ``sys.modules`` checked."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"

#: never on the analyze path of a points table (--json, no --out)
NEVER = ("numpy.ma", "matplotlib", "zenoh", "weasyprint", "jinja2", "gtc", "asyncio",
         "axiscal.bus", "axiscal.daemon", "axiscal.store", "axiscal.worker", "axiscal.artefacts", "axiscal.controllers",
         "axiscal.evaluation.legacy", "axiscal.evaluation.dwells", "axiscal.evaluation.conformity",
         "axiscal.evaluation.plots", "axiscal.evaluation.report", "axiscal.evaluation.uncertainty",
         "axiscal.schemas.jobs", "axiscal.schemas.runs", "axiscal.schemas.program", "axiscal.schemas.codec")

CODE = """\
import atexit, gc, json, os, sys
from axiscal.clients.cli import main
sys.argv = ['axiscal', 'analyze', sys.argv[1], '--json']
try:
    main()
except SystemExit as exc:
    assert not exc.code, exc.code
facts = {'modules': sorted(sys.modules), 'openblas': os.environ.get('OPENBLAS_NUM_THREADS'), 'gc': gc.isenabled()}
import numpy
facts['hugepage'] = numpy._core.multiarray._get_madvise_hugepage()
if 'pyarrow' in sys.modules:
    facts['arrow_pool'] = sys.modules['pyarrow'].default_memory_pool().backend_name
if os.path.exists('/proc/self/maps'):
    maps = lambda: sum(1 for _ in open('/proc/self/maps'))
    before = maps()
    big = numpy.ones(8 << 20)  # 64 MB: above glibc's largest dynamic mmap threshold (32 MB)
    facts['new_mappings'] = maps() - before
    import threading
    before = maps()
    t = threading.Thread(target=lambda: numpy.ones(1 << 16).sum())  # a new thread: its own arena, or the one
    t.start(); t.join()
    facts['thread_mappings'] = maps() - before
atexit._run_exitfuncs()
facts['frozen'] = gc.get_freeze_count()
sys.stderr.write(json.dumps(facts))
"""


def _facts(path: Path, env: dict[str, str] | None = None) -> dict:
    p = subprocess.run([sys.executable, "-c", CODE, str(path)], capture_output=True, text=True, timeout=60, env=env)
    assert p.returncode == 0 and p.stdout.lstrip().startswith("{"), p.stderr[-2000:]
    return json.loads(p.stderr)


def _modules(path: Path) -> set[str]:
    return set(_facts(path)["modules"])


def _big_csv(path: Path) -> Path:
    """Just over the size that goes through pyarrow's reader (points.BIG_CSV_BYTES)."""
    from axiscal.evaluation.points import BIG_CSV_BYTES

    rows, n = ["target_mm,run,direction,actual_mm\n"], 0
    size = len(rows[0])
    while size <= BIG_CSV_BYTES:
        t, r = 10.0 * (n % 10 + 1), n // 20 + 1
        row = f"{t},{r},{'up' if n % 20 < 10 else 'down'},{t + 1e-6 * (n % 7):.7f}\n"
        rows.append(row)
        size, n = size + len(row), n + 1
    path.write_text("".join(rows))
    return path


@pytest.mark.parametrize("kind, also_never", [
    ("small csv", ("polars", "pyarrow")),
    ("parquet", ("polars", "pyarrow.compute", "pyarrow.dataset", "pandas", "pyarrow.parquet", "pyarrow.fs", "ssl")),
    ("big csv", ("polars", "pyarrow.compute", "pyarrow.dataset", "pandas")),
])
def test_analyze_imports_only_what_its_input_needs(tmp_path: Path, kind: str, also_never: tuple[str, ...]):
    if kind == "small csv":
        path = shutil.copy(EXAMPLES / "points-10x5.csv", tmp_path / "p.csv")
    elif kind == "parquet":
        path = shutil.copy(EXAMPLES / "points-10x5.parquet", tmp_path / "p.parquet")
    else:
        path = _big_csv(tmp_path / "big.csv")
    loaded = _modules(Path(path))
    assert "axiscal.evaluation.iso230_2" in loaded  # it did evaluate
    unwanted = sorted(m for m in loaded if any(m == n or m.startswith(n + ".") for n in (*NEVER, *also_never)))
    assert unwanted == []


def test_the_process_settings_analyze_makes_unless_the_user_chose(tmp_path: Path):
    """Measured under load (clients/cli/analyze.py tune_process): no OpenBLAS thread pool, no
    huge pages for numpy's arrays, pyarrow on the C heap, glibc keeping freed big blocks, no
    cyclic collector, no last full collection."""
    path = Path(shutil.copy(EXAMPLES / "points-10x5.parquet", tmp_path / "p.parquet"))
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMPY_MADVISE_HUGEPAGE", "ARROW_DEFAULT_MEMORY_POOL", "MALLOC_MMAP_THRESHOLD_",
                         "OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    facts = _facts(path, env)
    assert facts["hugepage"] is False and facts["arrow_pool"] == "system" and facts["frozen"] > 10_000
    assert facts["openblas"] == "1" and facts["gc"] is False
    if "new_mappings" in facts and sys.platform == "linux" and os.confstr("CS_GNU_LIBC_VERSION"):
        assert facts["new_mappings"] == 0  # from the heap, not a fresh mapping
        assert facts["thread_mappings"] <= 2  # its stack and guard page, no arena of its own (M_ARENA_MAX; 4 before)
    chosen = _facts(path, {**env, "NUMPY_MADVISE_HUGEPAGE": "1", "ARROW_DEFAULT_MEMORY_POOL": "mimalloc",
                           "OPENBLAS_NUM_THREADS": "2"})
    assert chosen["hugepage"] is True and chosen["arrow_pool"] == "mimalloc" and chosen["openblas"] == "2"
