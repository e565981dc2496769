"""How a legacy time-series export is recognised: its header word and its column spellings.

Apart from :mod:`.legacy` (the reader) so that ``axiscal analyze`` on a points table
can ask "is this a legacy export?" without importing the reader and the dwell finder
(issue 16: the analyze command imports only what its input needs).
"""

from __future__ import annotations

import os

MAGIC = "axiscal legacy time-series"

#: canonical column -> the spellings an export may use (lower case)
COLUMN_SPELLINGS: dict[str, tuple[str, ...]] = {
    "time_s": ("time_s", "time", "t", "t_s", "timestamp"),
    "ch1": ("ch1", "ch1_mm", "ch1_um", "channel1", "x1"),
    "ch2": ("ch2", "ch2_mm", "ch2_um", "channel2", "x2"),
    "ch3": ("ch3", "ch3_mm", "ch3_um", "channel3", "x3"),
    "air_temp_c": ("temperature_c", "temperature", "air_temp_c", "temp_c", "temp"),
    "pressure_pa": ("pressure_pa", "pressure", "air_pressure_pa"),
    "wavelength_nm": ("wavelength_nm", "wavelength"),
    "humidity_pct": ("humidity_pct", "humidity"),
    "material_temp_c": ("material_temp_c",),
}


def is_legacy_file(path: str | os.PathLike[str]) -> bool:
    """True for a text file whose header says it is a legacy export, or whose columns are
    a time series (a time and a channel column, no ``target_mm``)."""
    try:
        with open(path, encoding="utf-8-sig", errors="replace") as fh:
            head = [fh.readline() for _ in range(64)]
    except OSError:
        return False
    if any(MAGIC in line.lower() for line in head if line.startswith("#")):
        return True
    if head and head[0].startswith("PAR1"):
        return False
    names = next((line for line in head if line.strip() and not line.startswith("#")), "")
    cols = {c.strip().lower() for c in names.replace(";", ",").replace("\t", ",").split(",")}
    has_time = bool(cols & set(COLUMN_SPELLINGS["time_s"]))
    has_ch = bool(cols & (set(COLUMN_SPELLINGS["ch2"]) | set(COLUMN_SPELLINGS["ch1"])))
    return has_time and has_ch and "target_mm" not in cols
