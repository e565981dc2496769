"""Pure evaluation engine: ISO 230-2:2014 / VDI 3441 figures, compensation, environment.

Imports numpy only (polars/pyarrow lazily, for Parquet, big CSV and legacy files) and
nothing of the bus or the drivers, so it runs offline, in the analysis worker and in
``axiscal analyze`` alike. All deviations are in µm, positions in mm, angles in µrad.

Public API
==========

Input (:mod:`.points`, :mod:`.legacy`)
    ``load_points(path) -> Points`` — CSV or Parquet points table, validated.
    ``as_points(data) -> Points`` — from a path, polars/pandas DataFrame, pyarrow Table,
    dict of columns or list of row dicts. ``make_points(target_mm, run, up, deviation_um,
    extra=None)`` from arrays (a daemon's run: the table of
    ``axiscal.store.tables.points_table``). ``Points`` has ``target_mm, run, up (bool), deviation_um,
    extra: dict[str, ndarray], source`` and ``actual_mm``, ``directions``, ``column(name)``.
    ``read_legacy(path, options=None) -> LegacyImport`` (``.points``, ``.samples``,
    ``.dwells``, ``.ignored``, ``.header``, ``.options``); ``infer_points(columns,
    LegacyOptions(...))`` does the same from sample arrays (e.g. a samples store);
    ``is_legacy_file(path)``.

Figures
    ``evaluate(points) -> IsoResult`` with ``.metrics: dict[str, float]`` (exactly the
    keys of ``axiscal.schemas.METRIC_KEYS`` that apply), ``.positions: PositionTable``
    (columns ``target_mm, n_up, n_down, mean_up_um, s_up_um, R_up_um,
    mean_up_plus_2s_um, mean_up_minus_2s_um`` (same for down), ``mean_um, B_um, R_um``;
    ``.records()`` gives JSON-ready rows), ``.directions``, ``.bidirectional``,
    ``.n_points``, ``.runs``.
    ``evaluate_vdi3441(iso) -> VdiResult`` (``.metrics``: ``vdi3441.VDI_KEYS`` P, Pa, Ps, Ps_mean, U, U_mean).
    ``conformance.assess(iso, execution=None)`` -> ``{"iso230_2": Verdict, "vdi3441": Verdict}``.
    ``correct_to_reference(points, expansion_ppm_per_k, reference_c=20, datum_mm=0)``.
    ``evaluate_angles(points, pitch_baseline_mm, yaw_baseline_mm) -> AngleResult | None``;
    ``angles.apply_beam_sign(points, beam_sign, datum_mm)``, ``angles.angle_convention(...)``.
    ``summarize_environment(points.extra, reference_c=20) -> dict[str, float]``.

Compensation (:mod:`.compensation`)
    ``compensation_table(iso, directional=False, zero_at_mm=None) -> CompensationTables``
    (``.to_csv()``, ``.to_json()``, ``.to_dict()``, ``.to_schema_dict()``). The controller
    files made of it are :mod:`axiscal.controllers` (``acs.acs_program``,
    ``sinumerik.siemens_eec``, ``fanuc.fanuc_pitch_error``, ``files.controller_files``).

Everything at once (:mod:`.analysis`, :mod:`.outputs`)
    ``analyze(data, AnalysisOptions(...)) -> Analysis`` (points, iso, vdi, compensation,
    environment, angles, options, raw_points, legacy, conformance, angle_convention);
    ``results_document(a)``,
    ``data_document(a)``, ``summary_document(a)`` (the ``--json`` object) as plain dicts;
    ``write_outputs(a, out_dir) -> list[Path]`` writes :data:`OUTPUT_FILES`.

Errors
    Every problem with the data is an ``InputError`` (a ``ValueError``) whose message is
    one line naming the file, row/line and column.
"""

from axiscal.schemas.lazy import lazy_exports

#: exported name -> the module that defines it: loaded on first use (PEP 562, schemas/lazy.py), so that
#: ``from axiscal.evaluation.analysis import analyze`` does not import the legacy reader,
#: the controller files and the conformity statement a points table does not need (issue 16)
_EXPORTS = {
    **dict.fromkeys(("Analysis", "AnalysisOptions", "analyze", "load_input"), ".analysis"),
    **dict.fromkeys(("AngleResult", "evaluate_angles"), ".angles"),
    **dict.fromkeys(("CompensationTables", "compensation_table"), ".compensation"),
    "summarize_environment": ".environment",
    "InputError": ".errors",
    **dict.fromkeys(("IsoResult", "PositionTable", "evaluate"), ".iso230_2"),
    **dict.fromkeys(("LegacyImport", "LegacyOptions", "infer_points", "is_legacy_file", "read_legacy"), ".legacy"),
    **dict.fromkeys(("OUTPUT_FILES", "data_document", "results_document", "summary_document", "write_outputs"),
                    ".outputs"),
    **dict.fromkeys(("Points", "as_points", "load_points", "make_points"), ".points"),
    "correct_to_reference": ".thermal",
    **dict.fromkeys(("VdiResult", "evaluate_vdi3441"), ".vdi3441"),
}


__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS, globals())
