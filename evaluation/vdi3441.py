"""VDI/DGQ 3441 positioning figures, computed from the ISO 230-2 per-position statistics.

Per position j (µm), from the two directional means and standard deviations (n − 1):

* U_j = x̄↑_j − x̄↓_j, reversal span (Umkehrspanne); its size |U_j| is used below
* s̄_j = (s↑_j + s↓_j) / 2 — the **arithmetic mean of the two directional standard
  deviations** (not a pooled s, not the s of all 2n readings)
* Ps_j = 6 s̄_j + |U_j|, position scatter (Positionsstreubreite)
* x̄_j = (x̄↑_j + x̄↓_j) / 2

Axis figures:

* U = mean |U_j| (mean reversal span), U_max = max |U_j|
* Ps = max Ps_j (maximum position scatter), Ps_mean = mean Ps_j
* Pa = max x̄_j − min x̄_j (position deviation)
* P = max(x̄_j + Ps_j/2) − min(x̄_j − Ps_j/2) (position uncertainty: the envelope of the
  scatter bands along the travel, the VDI counterpart of ISO's A; never more than Pa + Ps)

For a unidirectional test there is no reversal: U and U_max are absent, s̄_j = s_j and
Ps_j = 6 s_j, x̄_j is that direction's mean.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .iso230_2 import IsoResult

VDI_KEYS = ("P", "Pa", "Ps", "Ps_mean", "U", "U_max")


@dataclass(frozen=True, slots=True, eq=False)
class VdiResult:
    metrics: dict[str, float]
    U_um: np.ndarray | None
    Ps_um: np.ndarray
    s_mean_um: np.ndarray

    def position_columns(self) -> dict[str, np.ndarray]:
        cols = {"vdi_s_mean_um": self.s_mean_um, "vdi_Ps_um": self.Ps_um}
        if self.U_um is not None:
            cols["vdi_U_um"] = self.U_um
        return cols


def evaluate_vdi3441(iso: IsoResult) -> VdiResult:
    pos = iso.positions
    if iso.bidirectional:
        u = pos["mean_up_um"] - pos["mean_down_um"]
        s_mean = (pos["s_up_um"] + pos["s_down_um"]) / 2.0
        ps = 6.0 * s_mean + np.abs(u)
        x = pos["mean_um"]
    else:
        d = iso.directions[0]
        u = None
        s_mean = pos[f"s_{d}_um"]
        ps = 6.0 * s_mean
        x = pos[f"mean_{d}_um"]
    pa = float(np.max(x) - np.min(x))
    p = float(np.max(x + ps / 2.0) - np.min(x - ps / 2.0))
    metrics = {"P": p, "Pa": pa, "Ps": float(np.max(ps)), "Ps_mean": float(np.mean(ps))}
    if u is not None:
        metrics["U"] = float(np.mean(np.abs(u)))
        metrics["U_max"] = float(np.max(np.abs(u)))
    return VdiResult(metrics, u, ps, s_mean)
