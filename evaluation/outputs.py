"""The documents of an analysis (seed §5.4.3), as plain dicts, and the files they go to.

``results.json`` — compact, what the result view and the certificate need::

    {"format": "axiscal.results", "version": 1, "source": ..., "points": 100,
     "directions": ["up", "down"], "targets_mm": [...], "runs": [1, 2, 3, 4, 5],
     "axis_parameters": {"A": .., "A_up": .., ... "B_mean": ..},        # µm, METRIC_KEYS
     "vdi3441": {"P": .., "Pa": .., "Ps": .., "Ps_mean": .., "U": .., "U_mean": ..},  # µm, VDI_KEYS
     "conformance": {"iso230_2": {"conforms": true, "reasons": []},
                     "vdi3441": {"conforms": false, "reasons": ["..."]}},          # conformance.py
     "temperature_pressure_metrics": {"temperature_c_mean": .., ..., "offset_to_reference_c": ..},
     "angles": {"pitch_range_urad": .., "yaw_range_urad": ..},
     "angle_convention": {"units": "µrad", "beam_sign": 1, "pitch": {"formula": .., "iso230_1": "EBX", ..}, ..}
                         | {} (no angles),                                          # angles.angle_convention
     "options": {...AnalysisOptions...}, "meta": {...},
     "uncertainty": {"E": {"U_um": .., "k": 2, "u_um": .., "contributions": [..]}, .., "basis": {..}},  # uncertainty.model
     "conformity": {"decision_rule": .., "statement": .., "figures": {"E": {"value_um", "tolerance_um", "U_um",
                    "verdict", "reason"}}, "overall": "pass"|"fail"|"undecided"|"not assessed"},  # conformity.py
     # with the run-start document (a daemon run): evaluation/traceability/sections.py
     "traceability": [{"role", "name", "certificate", "lab", "date", "due", "U", "overdue", "overdue_accepted"}, ..],
     "laboratory": {..} | null, "customer": {..} | null, "item": {..} | null,
     "statements": {"wavelength_compensation": "..", "material_correction": {"applied": .., "text": .., ..}}}

``data.json`` — everything needed to redraw plots and regenerate the certificate::

    {"format": "axiscal.data", "version": 1,
     "processed": {"target_mm": [..], "run": [..], "direction": ["up", ..], "actual_mm": [..],
                   "deviation_um": [..], <optional columns: ch1_mm.., pitch_urad, yaw_urad,
                   air_temp_c, pressure_pa, thermal_correction_um, time_s ...>},   # columnar
     "runs_data": [{"run": 1, "direction": "up", "targets_mm": [..], "deviations_um": [..]}, ..],
     "results": {"up": [{"target_mm", "n", "mean_um", "s_um", "R_um", "plus_2s_um", "minus_2s_um"}, ..],
                 "down": [...]},
     "bi_result": [{"target_mm", "mean_um", "B_um", "R_um"}, ..],      # bidirectional only
     "positions": [<one record of the full per-position table>, ..],
     "axis_parameters": {...}, "vdi3441": {...}, "vdi3441_positions": [...], "conformance": {...},
     "angles": {"positions": [...], "metrics": {...}} | null, "angle_convention": {...},
     "environment": {...}, "correction_table": {...CompensationTables.to_dict()...},
     "legacy": {"samples": .., "dwells": .., "ignored": [..], "header": {..}} | null}

Non-finite numbers (a sensor missing at one point) are written as ``null``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .analysis import Analysis
from .conformance import conformance_document
from .errors import InputError
from .points import Points

if TYPE_CHECKING:  # the controller files and the conformity statement load with the files that need them
    from axiscal.controllers.files import ControllerOptions

    from .legacy import LegacyImport

FORMAT_VERSION = 1


def _clean(x: Any) -> Any:
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_clean(v) for v in x]
    return x


def _column_list(v: np.ndarray) -> list[Any]:
    if v.dtype.kind == "f" and not np.isfinite(v).all():
        return [None if not np.isfinite(e) else e for e in v.tolist()]
    return v.tolist()


def results_document(a: Analysis, meta: dict[str, Any] | None = None, start: dict[str, Any] | None = None) -> dict[str, Any]:
    doc: dict[str, Any] = {
        "format": "axiscal.results",
        "version": FORMAT_VERSION,
        "source": a.source,
        "points": a.iso.n_points,
        "directions": list(a.iso.directions),
        "targets_mm": a.iso.targets_mm.tolist(),
        "runs": list(a.iso.runs),
        "axis_parameters": dict(a.iso.metrics),
        "vdi3441": dict(a.vdi.metrics),
        "conformance": conformance_document(a.conformance),
        "temperature_pressure_metrics": dict(a.environment),
        "angles": dict(a.angles.metrics) if a.angles else {},
        "angle_convention": dict(a.angle_convention),
        "options": dataclasses.asdict(a.options),
        "meta": dict(meta or a.meta),
    }
    from .conformity import conformity_document
    from .uncertainty import uncertainty_section  # gtc loads with the first document, not with the CLI
    from .traceability import stated_budget_inputs, traceability_sections

    # issue 14 item 1: the caller's inputs (a drift test's E_VE) with the laser's and sensors' U from the instruments' certificates
    doc["uncertainty"] = uncertainty_section(_clean(doc), inputs=stated_budget_inputs(start, a.budget))
    doc["conformity"] = conformity_document(doc, a.context.conformity)  # after "uncertainty": it reads U
    if start is not None:  # issue 14 items 2-3: instruments, laboratory, customer, item, statements
        doc.update(traceability_sections(start, _clean(doc)))
    return _clean(doc)


def data_document(a: Analysis) -> dict[str, Any]:
    p = a.points
    processed: dict[str, Any] = {
        "target_mm": p.target_mm.tolist(),
        "run": p.run.tolist(),
        "direction": np.where(p.up, "up", "down").tolist(),
        "actual_mm": p.actual_mm.tolist(),
        "deviation_um": p.deviation_um.tolist(),
    }
    if a.angles is not None:
        if a.angles.pitch_urad is not None:
            processed["pitch_urad"] = _column_list(a.angles.pitch_urad)
        if a.angles.yaw_urad is not None:
            processed["yaw_urad"] = _column_list(a.angles.yaw_urad)
    for name, values in p.extra.items():
        processed.setdefault(name, _column_list(values))

    pos = a.iso.positions
    results: dict[str, list[dict[str, Any]]] = {}
    for d in a.iso.directions:
        results[d] = [
            {"target_mm": t, "n": n, "mean_um": m, "s_um": s, "R_um": r, "plus_2s_um": hi, "minus_2s_um": lo}
            for t, n, m, s, r, hi, lo in zip(
                pos["target_mm"].tolist(), pos[f"n_{d}"].tolist(), pos[f"mean_{d}_um"].tolist(),
                pos[f"s_{d}_um"].tolist(), pos[f"R_{d}_um"].tolist(), pos[f"mean_{d}_plus_2s_um"].tolist(),
                pos[f"mean_{d}_minus_2s_um"].tolist())
        ]
    bi = None
    if a.iso.bidirectional:
        bi = [{"target_mm": t, "mean_um": m, "B_um": b, "R_um": r}
              for t, m, b, r in zip(pos["target_mm"].tolist(), pos["mean_um"].tolist(), pos["B_um"].tolist(),
                                    pos["R_um"].tolist())]
    vdi_cols = a.vdi.position_columns()
    vdi_positions = [dict(zip(["target_mm", *vdi_cols], row))
                     for row in zip(pos["target_mm"].tolist(), *(c.tolist() for c in vdi_cols.values()))]
    angles = None
    if a.angles is not None:
        names = list(a.angles.positions)
        angles = {
            "positions": [dict(zip(names, row)) for row in zip(*(a.angles.positions[n].tolist() for n in names))],
            "metrics": dict(a.angles.metrics),
        }
    legacy = None
    if a.legacy is not None:
        legacy = {"samples": a.legacy.samples, "dwells": a.legacy.dwells, "ignored": list(a.legacy.ignored),
                  "header": dict(a.legacy.header), "options": dataclasses.asdict(a.legacy.options)}
    doc = {
        "format": "axiscal.data",
        "version": FORMAT_VERSION,
        "source": a.source,
        "processed": processed,
        "runs_data": runs_data(a),
        "results": results,
        "bi_result": bi,
        "positions": pos.records(),
        "axis_parameters": dict(a.iso.metrics),
        "vdi3441": dict(a.vdi.metrics),
        "vdi3441_positions": vdi_positions,
        "conformance": conformance_document(a.conformance),
        "angles": angles,
        "angle_convention": dict(a.angle_convention),
        "environment": dict(a.environment),
        "correction_table": a.compensation.to_dict(),
        "options": dataclasses.asdict(a.options),
        "legacy": legacy,
    }
    return _clean(doc)


def runs_data(a: Analysis) -> list[dict[str, Any]]:
    """Deviations grouped by run and direction, sorted by target (the run-by-run plot)."""
    p = a.points
    out: list[dict[str, Any]] = []
    order = np.lexsort((p.target_mm, ~p.up, p.run))
    run, up, tgt, dev = p.run[order], p.up[order], p.target_mm[order], p.deviation_um[order]
    key = run * 2 + (~up).astype(np.int64)
    cuts = np.flatnonzero(np.diff(key)) + 1
    for lo, hi in zip(np.concatenate(([0], cuts)), np.concatenate((cuts, [key.size]))):
        out.append({"run": int(run[lo]), "direction": "up" if up[lo] else "down",
                    "targets_mm": tgt[lo:hi].tolist(), "deviations_um": dev[lo:hi].tolist()})
    return out


def import_document(points: Points, legacy: LegacyImport | None) -> dict[str, Any]:
    """How the input was read, for ``analyze --json`` (key ``import``): the format and dialect
    (``read_as``: "separator ';', decimal ',', BOM"), and for a time series the stillness
    thresholds used and every dwell that is not a point, with its time span and reason."""
    doc: dict[str, Any] = dict(points.read_as) if points.read_as else {"format": "table"}
    if legacy is not None:
        doc["dwells"] = legacy.dwells
        doc["points"] = len(legacy.points)
        if legacy.detection is not None:
            doc["detection"] = legacy.detection.as_dict()
            doc["detection_text"] = legacy.detection.describe()
        doc["ignored"] = [d.as_dict() for d in legacy.ignored_dwells]
    return doc



def summary_document(a: Analysis) -> dict[str, Any]:
    """What ``axiscal analyze --json`` prints: metrics (µm), the per-position table and the rest."""
    pos = a.iso.positions.records()
    vdi_cols = a.vdi.position_columns()
    for i, rec in enumerate(pos):
        for name, values in vdi_cols.items():
            rec[name] = float(values[i])
    if a.angles is not None:
        for name, values in a.angles.positions.items():
            if name != "target_mm":
                for i, rec in enumerate(pos):
                    rec[name] = float(values[i])
    doc: dict[str, Any] = {
        "source": a.source,
        "points": a.iso.n_points,
        "directions": list(a.iso.directions),
        "metrics": dict(a.iso.metrics),
        "positions": pos,
        "vdi3441": dict(a.vdi.metrics),
        "conformance": conformance_document(a.conformance),
    }
    if a.environment:
        doc["environment"] = dict(a.environment)
    if a.angles is not None:
        doc["angles"] = dict(a.angles.metrics)
        doc["angle_convention"] = dict(a.angle_convention)
    doc["compensation"] = a.compensation.to_dict()
    doc["import"] = import_document(a.raw_points, a.legacy)
    if a.legacy is not None:
        doc["legacy"] = {"samples": a.legacy.samples, "dwells": a.legacy.dwells, "ignored": list(a.legacy.ignored)}
    return _clean(doc)


def encode_json(doc: Any) -> bytes:
    import msgspec

    return msgspec.json.format(msgspec.json.encode(doc), indent=1)


#: file name -> what is in it (also the order they are written in)
OUTPUT_FILES = {
    "results.json": "compact results (axis parameters, VDI 3441, environment)",
    "data.json": "processed points, run data, per-direction statistics, correction table",
    "compensation.csv": "correction table per target: −x̄ in mm, added to the command",
    "compensation.json": "the same table as axiscal.schemas.CompensationTable (−x̄ in mm, added to the command)",
    "compensation-acs.prg": "ACSPL+ program for ACS SPiiPlus: ERRORUNMAP, ERRORMAP1D, ERRORMAPON; −x̄ in user units (mm), added to the command",
    "compensation-siemens-eec.ini": "SINUMERIK EEC table: $AA_ENC_COMP = the measured error +x̄ in mm, 0 at the reference point (a positive value moves the axis negative)",
    "compensation-fanuc.txt": "FANUC pitch error parameters: increments of −x̄ per interval out from the reference position, in the increment unit (IS-B 1 µm, IS-C 0.1 µm)",
}

#: controller (:func:`~axiscal.controllers.files.controller_files`) -> its file in :data:`OUTPUT_FILES`
CONTROLLER_FILES = {"acs": "compensation-acs.prg", "siemens": "compensation-siemens-eec.ini",
                    "fanuc": "compensation-fanuc.txt"}


def write_outputs(a: Analysis, out_dir: str | os.PathLike[str], *, acs_axis: int | None = None,
                  meta: dict[str, Any] | None = None, controller: ControllerOptions | None = None,
                  refused: str = "raise", sections: dict[str, Any] | None = None,
                  start: dict[str, Any] | None = None) -> list[Path]:
    """Write every file of :data:`OUTPUT_FILES` into ``out_dir`` (created); returns the paths.

    ``controller`` sets the controller files (step, reference point, FANUC options, size
    limits). A table a controller cannot take raises :class:`~.errors.InputError` before
    any file is written (``refused="raise"``), or — ``refused="note"`` — that file holds
    one comment line saying why (see :func:`~axiscal.controllers.files.controller_files`).
    """
    from axiscal.controllers import TableError
    from axiscal.controllers.files import ControllerOptions, controller_files

    opts = controller or ControllerOptions()
    if acs_axis is not None:
        opts = dataclasses.replace(opts, acs_axis=acs_axis)
    try:
        machines = controller_files(a.compensation, opts, refused=refused)
    except TableError as exc:
        raise InputError(str(exc)) from None
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    texts: dict[str, bytes] = {
        "results.json": encode_json({**results_document(a, meta, start), **(sections or {})}),  # sections: top-level keys of other concerns
        "data.json": encode_json(data_document(a)),
        "compensation.csv": a.compensation.to_csv().encode(),
        "compensation.json": a.compensation.to_json().encode(),
        **{CONTROLLER_FILES[name]: text.encode() for name, text in machines.items()},
    }
    paths = []
    for name, body in texts.items():
        path = out / name
        path.write_bytes(body)
        paths.append(path)
    return paths
