"""Environment summary of a test (seed §5.4: mean/min/max temperature and pressure, ΔT,
offset to the reference temperature) — for the certificate and for flagging odd runs;
the interferometer already compensates the refractive index, so nothing is corrected here.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

_FIELDS = (
    ("air_temp_c", "temperature_c"),
    ("pressure_pa", "pressure_pa"),
    ("humidity_pct", "humidity_pct"),
    ("wavelength_nm", "wavelength_nm"),
    ("material_temp_c", "material_temp_c"),
)


def summarize_environment(columns: Mapping[str, np.ndarray], reference_c: float = 20.0) -> dict[str, float]:
    """Flat summary: ``<quantity>_mean/_min/_max`` for each quantity present, plus
    ``delta_t_c`` (max − min air temperature), ``reference_c`` and ``offset_to_reference_c``
    (mean air temperature − reference). Empty when no environment column is present.
    NaN cells (a sensor missing for some points) are skipped.
    """
    out: dict[str, float] = {}
    for column, name in _FIELDS:
        values = columns.get(column)
        if values is None:
            continue
        v = np.asarray(values, dtype=np.float64)
        finite = np.isfinite(v)
        if not finite.all():  # a copy only when a sensor was missing somewhere
            v = v[finite]
        if v.size == 0:
            continue
        out[f"{name}_mean"] = float(np.mean(v))
        out[f"{name}_min"] = float(np.min(v))
        out[f"{name}_max"] = float(np.max(v))
        if column == "air_temp_c":
            out["delta_t_c"] = float(np.max(v) - np.min(v))
            out["reference_c"] = float(reference_c)
            out["offset_to_reference_c"] = float(np.mean(v) - reference_c)
        if column == "wavelength_nm":
            out["wavelength_span_nm"] = float(np.max(v) - np.min(v))
    return out
