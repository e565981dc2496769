"""Every artefact of a run, from its stored Parquet: the one code path of the worker and
of ``axiscal report``, so regenerating years later gives the same numbers.

Order of writing: ``results.json``, ``data.json`` and the compensation files (by the
engine's :func:`~axiscal.evaluation.outputs.write_outputs`, exactly what ``axiscal
analyze --out`` writes), ``report.html``, the plots (with plot processes drawn meanwhile, from the
start: :func:`.plotpool.start_plots`), ``report.pdf``, ``certificate.dcc.xml`` (:mod:`..dcc`) and — last — the
manifest ``artefacts.json``. The manifest is the completion marker: a run directory
without it (a worker killed half-way) is redone from the start.
"""

from __future__ import annotations

import dataclasses
import json
import os
from collections.abc import Sequence
from dataclasses import dataclass, field
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

from axiscal.schemas.provenance import sha256

from axiscal.evaluation.analysis import Analysis, analyze
from axiscal.evaluation.conformance import conformance_document
from axiscal.evaluation.conformity import conformity_summary
from axiscal.evaluation.dcc import DCC_FILE, DCCError, write_dcc
from axiscal.evaluation.errors import InputError
from axiscal.evaluation.outputs import OUTPUT_FILES, write_outputs
from axiscal.evaluation.plots import PLOT_FILES, PLOT_KINDS
from axiscal.evaluation.report.asfound import certificate_section as as_found_section, results_sections
from axiscal.evaluation.report.conformity_section import conformity_section
from axiscal.evaluation.report.approval import certificate_view
from axiscal.evaluation.report.context import NOT_VERIFIED, certificate_context
from axiscal.evaluation.report.render import render_html, write_pdf
from axiscal.evaluation.report.rundata import RunData, analysis_options, program_context
from axiscal.store.layout import POINTS_FILE, START, STORE_FILES, UnsafeRunPath, run_dir as layout_run_dir
from axiscal.store.reader import StoreError, read_docs, read_run

from .certificate import add_to_results, run_certificate
from .plotpool import start_plots
from .seal import Sealer, add_signature, drop_stale, sealing, signature_record

MANIFEST = "artefacts.json"
REPORT_HTML = "report.html"
REPORT_PDF = "report.pdf"
MANIFEST_FORMAT = "axiscal.artefacts"

MEDIA_TYPES = {
    ".pdf": "application/pdf",
    ".png": "image/png",
    ".json": "application/json",
    ".csv": "text/csv",
    ".html": "text/html",
    ".parquet": "application/vnd.apache.parquet",
    ".prg": "text/plain",
    ".ini": "text/plain",
    ".txt": "text/plain",
    ".xml": "application/xml",
    ".sig": "application/xml",  # the DCC's detached XML-DSig: an XML document (RFC 7303); not CMS application/pkcs7-signature
}


def software_version() -> str:
    try:
        return f"axiscal {version('axiscal')}"
    except PackageNotFoundError:  # pragma: no cover - a bare checkout
        return "axiscal (unknown version)"


def media_type(name: str) -> str:
    return MEDIA_TYPES.get(Path(name).suffix.lower(), "application/octet-stream")


@dataclass(slots=True, eq=False)
class BuildResult:
    """What was made for one run. ``error`` is set (and ``analysis`` None) when the data
    cannot be evaluated — too few runs in an aborted test, say; the store is kept."""

    run: RunData
    out_dir: Path
    names: list[str]
    manifest: dict[str, Any]
    analysis: Analysis | None = None
    error: str | None = None
    plots: dict[str, Path] = field(default_factory=dict)


def parse_plots(text: str | Sequence[str] | None) -> list[str] | None:
    """``"bidirectional,runs"`` → kinds; ``"none"``/``""`` → no plots; None → the program's choice."""
    if text is None:
        return None
    items = [t.strip() for t in (text.split(",") if isinstance(text, str) else text)]
    items = [t for t in items if t]
    if items in ([], ["none"]):
        return []
    if items == ["all"]:
        return list(PLOT_KINDS)
    bad = [t for t in items if t not in PLOT_KINDS]
    if bad:
        raise InputError(f"unknown plot {bad[0]!r} (choose from {', '.join(PLOT_KINDS)}, all or none)")
    return list(dict.fromkeys(items))


def results_meta(run: RunData, sw: str) -> dict[str, Any]:
    start = run.start
    prog = run.program
    return {
        "run_id": run.run_id,
        "job_id": start.get("job_id", ""),
        "cell": start.get("cell", ""),
        "axis": prog.get("axis", ""),
        "status": (run.stop or {}).get("status", ""),
        "input": POINTS_FILE,
        "input_sha256": run.input_sha256,
        "software_version": sw,
    }


def as_found_docs(run: RunData) -> tuple[dict[str, Any], dict[str, Any], dict[str, Any]] | None:
    """(results.json, start.json, compensation.json) of an as-left run's as-found run, from the same
    data directory; None for any other run, or when they cannot be read (results.json says so)."""
    found_id = run.start.get("as_found_run")
    if not found_id:
        return None
    d = run.run_dir
    root = d.parents[3] if len(d.parents) > 3 and d.parents[2].name.startswith("cell=") else d.parents[1]
    try:
        found = layout_run_dir(root, found_id, run.start.get("cell") or None)
        return tuple(json.loads((found / name).read_bytes()) for name in ("results.json", START, "compensation.json"))  # type: ignore[return-value]
    except (OSError, ValueError, UnsafeRunPath):
        return None


def load_run(run_dir: str | os.PathLike[str]) -> RunData:
    """The stored run in ``run_dir``; a store that cannot be read is an :class:`InputError`."""
    try:
        return RunData.from_stored(read_run(run_dir), source=POINTS_FILE)
    except StoreError as exc:
        raise InputError(str(exc)) from None


def build_artefacts(run_dir: str | os.PathLike[str], out_dir: str | os.PathLike[str] | None = None, *,
                    plots: Sequence[str] | None = None, sw: str | None = None, verification: str = "",
                    budget: Any = None, seal: Sealer | None = None) -> BuildResult:
    """Evaluate the stored run in ``run_dir`` and write every artefact into ``out_dir``
    (default: the run directory). ``plots`` overrides the program's ``report.plots``.
    ``verification``: the caller's statement of the signature check it made (on the certificate,
    in results.json and the summary); empty: the certificate says the data were not verified.
    ``budget``: the uncertainty budget's stated inputs (schemas.uncertainty.BudgetInputs; the worker
    passes the cell's latest drift test, store/drift.py); None: the documented defaults.
    ``seal``: the laboratory's key pair (:mod:`.seal`); signs report.pdf and the DCC of an *issued* certificate only."""
    run = load_run(run_dir)
    out = Path(out_dir) if out_dir is not None else run.run_dir
    out.mkdir(parents=True, exist_ok=True)
    sw = sw or software_version()
    (out / MANIFEST).unlink(missing_ok=True)
    drop_stale(out, DCC_FILE)  # an earlier issued build's signature never sits beside a re-rendered draft
    kinds = list(plots) if plots is not None else list(
        (run.program.get("report") or {}).get("plots") or PLOT_KINDS)

    names: list[str] = []
    left_out: dict[str, str] = {}
    analysis: Analysis | None = None
    error: str | None = None
    made: dict[str, Path] = {}
    try:
        analysis = analyze(run.points, analysis_options(run.start), context=program_context(run.start))
        analysis = dataclasses.replace(analysis, budget=budget)
    except InputError as exc:
        error = str(exc)
    if analysis is not None:
        plots_job = start_plots(analysis, out, kinds, env=run.env, t0=run.t0)  # drawn by the plot processes meanwhile, if any
        meta = results_meta(run, sw)
        meta["verification"] = verification or NOT_VERIFIED
        sections = results_sections(run.start, as_found_docs(run))  # as found / as left (issue 14 item 6)
        write_outputs(analysis, out, meta=meta, refused="note", sections=sections, start=run.start)  # a table a controller cannot take: a one-line note
        certificate = run_certificate(run.run_dir)  # number and approval state (issue 14), None: a test report
        add_to_results(out, certificate)
        signing = sealing(seal, certificate)  # None for a draft: drafts are never signed
        add_signature(out, signature_record(seal, certificate))
        names += list(OUTPUT_FILES)
        names += [PLOT_FILES[k] for k in plots_job.kinds]
        context = certificate_context(
            analysis, run_id=run.run_id, start=run.start, stop=run.stop, input_name=POINTS_FILE,
            input_sha256=run.input_sha256, software_version=sw,
            plots={k: PLOT_FILES[k] for k in plots_job.kinds}, plots_requested=kinds, verification=verification)
        context["conformity"] = conformity_section(json.loads((out / "results.json").read_bytes()))  # as written
        context["as_found"] = as_found_section(sections, analysis.iso.metrics)
        context["certificate"] = certificate_view(certificate)
        context["signature"] = json.loads((out / "results.json").read_bytes())["signature"]
        html = render_html(context)
        tmp = out / (REPORT_HTML + ".tmp")
        tmp.write_text(html, encoding="utf-8")
        os.replace(tmp, out / REPORT_HTML)
        write_pdf(html, out, out / REPORT_PDF, images=plots_job.png)  # waits for each plot when it lays it out
        made = plots_job.wait()
        if signing is not None:  # PAdES, before the DCC embeds report.pdf from disk
            signing.sign_pdf(out / REPORT_PDF)
        names += [REPORT_HTML, REPORT_PDF]
        try:  # the Digital Calibration Certificate, from the files just written (issue 14)
            names.append(write_dcc(out, run.start, run.stop))
            if signing is not None:  # detached XML-DSig; listed in the manifest, so removing it is a mismatch
                names.append(signing.sign_dcc(out / DCC_FILE).name)
        except DCCError as exc:
            left_out[DCC_FILE] = str(exc)
    store = [n for n in STORE_FILES if (out / n).is_file()]
    manifest = _manifest(run, out, store + names, analysis, error, sw, verification)
    if left_out:  # listed with why, never silently missing
        manifest["left_out"] = left_out
    _write_manifest(out, manifest)
    return BuildResult(run, out, store + names, manifest, analysis, error, made)


def record_unevaluated(run_dir: str | os.PathLike[str], error: str, *, sw: str | None = None,
                       verification: str = "") -> BuildResult:
    """A stored run the engine cannot even load (no point captured: cancelled before the
    first capture): the manifest lists its store and says why it was not evaluated, so the
    worker marks it once — and clients get a result saying so — instead of retrying it."""
    d = Path(run_dir)
    try:
        run = RunData(read_docs(d))
    except StoreError as exc:
        raise InputError(str(exc)) from None
    sw = sw or software_version()
    (d / MANIFEST).unlink(missing_ok=True)
    store = [n for n in STORE_FILES if (d / n).is_file()]
    manifest = _manifest(run, d, store, None, error, sw, verification)
    _write_manifest(d, manifest)
    return BuildResult(run, d, store, manifest, None, error)


def _write_manifest(out: Path, manifest: dict[str, Any]) -> None:
    data = json.dumps(manifest, indent=1, ensure_ascii=False).encode() + b"\n"
    tmp = out / (MANIFEST + ".tmp")
    tmp.write_bytes(data)
    os.replace(tmp, out / MANIFEST)


def _manifest(run: RunData, out: Path, names: list[str], a: Analysis | None, error: str | None,
              sw: str, verification: str = "") -> dict[str, Any]:
    files = []
    for n in names:
        body = (out / n).read_bytes()
        files.append({"name": n, "media_type": media_type(n), "size": len(body), "sha256": sha256(body)})
    stop = run.stop or {}
    summary: dict[str, Any] = {
        "run_id": run.run_id,
        "job_id": run.start.get("job_id", ""),
        "cell": run.start.get("cell", ""),
        "axis": run.program.get("axis", ""),
        "status": stop.get("status", "") if error is None else f"not evaluated: {error}",
        "metrics": dict(a.iso.metrics) if a else {},
        "vdi3441": dict(a.vdi.metrics) if a else {},
        "conformance": conformance_document(a.conformance) if a else {},
        "conformity": conformity_summary(json.loads((out / "results.json").read_bytes())) if a else None,
        "environment": dict(a.environment) if a else {},
        "artefacts": list(names),
        "input_sha256": run.input_sha256,
        "software_version": sw,
        "run_stop": run.stop,
        "verification": verification or NOT_VERIFIED,
    }
    return {
        "format": MANIFEST_FORMAT,
        "version": 1,
        "run_id": run.run_id,
        "stop": {"status": stop.get("status"), "time": stop.get("time"), "points": stop.get("points")},
        "error": error,
        "files": files,
        "summary": summary,
    }


def read_manifest(directory: str | os.PathLike[str]) -> dict[str, Any] | None:
    """The manifest of a directory when it is complete (every file listed is there), else None."""
    d = Path(directory)
    try:
        doc = json.loads((d / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(doc, dict) or doc.get("format") != MANIFEST_FORMAT:
        return None
    for entry in doc.get("files", []):
        p = d / entry.get("name", "")
        try:
            if p.stat().st_size != entry.get("size"):
                return None
        except OSError:
            return None
    return doc
