"""results.json / data.json documents and the thermal option, through ``analyze``."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from axiscal.evaluation import AnalysisOptions, analyze, data_document, results_document, write_outputs

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def test_documents_are_plain_json_and_consistent(tmp_path: Path) -> None:
    a = analyze(EXAMPLES / "points-10x5.csv", AnalysisOptions(pitch_baseline_mm=25, yaw_baseline_mm=25))
    res = results_document(a)
    data = data_document(a)
    json.dumps(res, allow_nan=False)
    json.dumps(data, allow_nan=False)
    assert res["axis_parameters"] == a.iso.metrics == data["axis_parameters"]
    assert res["targets_mm"] == [10.0 + 17 * i for i in range(10)]
    assert data["processed"]["pitch_urad"][0] == pytest.approx(float(a.angles.pitch_urad[0]))
    # runs_data holds each (run, direction) once with its 10 deviations, sorted by target
    seen = {(r["run"], r["direction"]) for r in data["runs_data"]}
    assert len(seen) == 10
    r1 = next(r for r in data["runs_data"] if r["run"] == 1 and r["direction"] == "down")
    assert r1["targets_mm"] == sorted(r1["targets_mm"])
    # bi_result and results agree with the position table
    for rec, up, bi in zip(data["positions"], data["results"]["up"], data["bi_result"]):
        assert up["mean_um"] == rec["mean_up_um"] and bi["B_um"] == rec["B_um"]
    paths = write_outputs(a, tmp_path)
    assert json.loads((tmp_path / "results.json").read_text()) == res
    assert len(paths) == 7


def test_material_correction_option_changes_the_figures_as_expected() -> None:
    plain = analyze(EXAMPLES / "points-10x5.csv")
    warm = analyze(EXAMPLES / "points-10x5.csv", AnalysisOptions(expansion_ppm_per_k=11.5))
    corr = warm.points.extra["thermal_correction_um"]
    mt = plain.points.extra["material_temp_c"]
    length = plain.points.actual_mm
    np.testing.assert_allclose(corr, (length / (1 + 11.5e-6 * (mt - 20)) - length) * 1000, atol=1e-9)
    assert warm.iso.metrics["E"] != plain.iso.metrics["E"]
    assert results_document(warm)["options"]["expansion_ppm_per_k"] == 11.5


def test_missing_sensor_values_become_null() -> None:
    rows = [dict(target_mm=t, run=r, direction=d, deviation_um=1.0 * r, air_temp_c=(20.0 if r == 1 else None))
            for t in (1.0, 2.0) for r in (1, 2) for d in ("up", "down")]
    a = analyze(rows)
    doc = data_document(a)
    assert None in doc["processed"]["air_temp_c"]
    json.dumps(doc, allow_nan=False)
