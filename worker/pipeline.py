"""One run's verified replay → its Parquet store → its artefacts.

The artefacts come from :func:`axiscal.evaluation.report.build_artefacts`, the one pipeline
``axiscal report`` runs too (results, plots, certificate, compensation files, manifest),
so a run regenerated offline years later gives the same numbers. What the worker adds is
only the marking of a run that cannot be evaluated (issue 12 item 7): no point captured,
or a store the engine refuses (too few runs in an aborted test) — the same every time, so
the manifest says why and the run is never retried.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Sequence

from axiscal.evaluation.errors import InputError
from axiscal.artefacts import BuildResult, build_artefacts, record_unevaluated
from axiscal.schemas import PointReplay, SampleReplay

from . import store
from .drift import budget_inputs, build_drift_run
from .approval import BUILD_LOCK, CertificateDesk


def build_run(d: Path, replay: PointReplay, samples: SampleReplay, *, plots: Sequence[str] | None, sw: str,
              verification: str = "", certificates: CertificateDesk | None = None) -> BuildResult:
    """Write the store into ``d`` and build the artefacts there; ``verification`` is the
    statement of the signature check (:class:`axiscal.schemas.provenance.Verified`).
    OSError (a full disk) propagates: that failure may pass, the caller retries.
    ``certificates``: numbers the run's certificate at its first build (:mod:`.approval`)."""
    with BUILD_LOCK:  # never beside an approval's re-render
        store.write_run_store(d, replay, samples, verification)
        if not replay.points:  # cancelled (or failed) before the first capture: nothing to evaluate
            return record_unevaluated(d, "no point was captured in this run", sw=sw, verification=verification)
        if replay.start.drift is not None:  # a drift test (issue 14): its own artefacts, its E_VE kept for later runs
            return build_drift_run(d, replay, sw=sw, verification=verification)
        if certificates is not None and replay.start is not None:
            certificates.ensure(d, replay.start.run_id)
        try:
            result = build_artefacts(d, plots=plots, sw=sw, verification=verification, budget=budget_inputs(d, replay.start),
                                     seal=certificates.seal if certificates is not None else None)  # issued only
        except InputError as exc:  # the store itself cannot be evaluated: the same every time
            result = record_unevaluated(d, str(exc), sw=sw, verification=verification)
        if result.error and certificates is not None and replay.start is not None:
            certificates.not_evaluated(d, replay.start.run_id, result.error)  # the gap in the numbers, explained
        give_back_memory()
        return result


def give_back_memory() -> None:
    """Return the memory a build freed to the OS (issue 16 goal 4): glibc's heap (``malloc_trim``)
    and pyarrow's pool (``MemoryPool.release_unused``: the store's Arrow buffers live in its
    mimalloc/jemalloc, outside glibc, which keeps freed segments — 5.6 MB given back after the
    first build, ~0.1 MB after each later one). A long-running worker's RSS then follows what
    it holds, not the high-water mark of the layout, plot and store buffers. pyarrow's docs warn
    the release may be expensive: 0.03–0.13 ms measured here, once per artefact set
    (benchmarks/NOTES.md). Each step is a no-op without its library (no glibc; pyarrow not
    loaded — never imported for this)."""
    try:
        import ctypes

        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):
        pass
    arrow = sys.modules.get("pyarrow")  # a build that read the store has it; never imported for this
    if arrow is not None:
        arrow.default_memory_pool().release_unused()
