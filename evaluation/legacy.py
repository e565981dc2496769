"""Import of the seed's time-series export (seed §5.4) and the file format we define for it.

File format (CSV, UTF-8): ``#`` header lines of ``key: value``, then one header row of
column names and one row per interferometer sample::

    # axiscal legacy time-series v1
    # unit: mm                      displacement unit of ch1..ch3: mm or um (µm)
    # channel: 2                    the displacement observable (seed: the centre beam)
    # beam_sign: 1                  -1 when the reading falls as the axis moves up
    # datum_mm: 10                  axis position where the interferometer was zeroed
    # targets_mm: 10,27,44          optional: the nominal targets
    # target_resolution_mm: 1       without targets: dwell positions are rounded to this
    # pitch_baseline_mm: 25         optional, for pitch/yaw from the three beams
    # yaw_baseline_mm: 25
    time_s,ch1,ch2,ch3,temperature_c,pressure_pa,wavelength_nm
    0.00,0.0000012,0.0000000,-0.0000008,20.13,98610.0,632.9908
    ...

Column names are matched case-insensitively; ``time``, ``ch1_mm``/``ch1_um``,
``air_temp_c``, ``pressure`` and the like are accepted, and a unit in a channel column
name (``ch2_um``) wins over the ``unit`` header line. Only ``time`` and the observable
channel are required. The unit may also be written ``# unit = µm``.

Inference (vectorised, ~1 s per 10 M samples after reading):

1. position = datum + beam_sign · reading (mm);
2. the samples are cut into blocks of ``block_s`` (at least 2 samples); a block is *still*
   when its span is below ``still_um`` and its mean is within ``still_um`` of the
   previous block's — consecutive still blocks form a dwell;
3. dwells shorter than ``min_dwell_s`` are dropped (reversals at the overrun points);
4. transients are excluded: the first ``settle_s`` and the last ``tail_s`` of every
   dwell do not count; the captured value is the mean of the rest (also of the other
   channels and of the environment columns);
5. the approach direction is the side the axis came from: the last block before the
   dwell (and after the previous one) that lies more than ``approach_um`` away from the
   dwell's value — the settling ring right before a dwell does not count; a dwell with
   no such move (the very start of the file) has no approach and is dropped;
6. the target is the nearest of ``targets_mm`` (within ``target_tolerance_mm``), or the
   dwell position rounded to ``target_resolution_mm`` (the seed's "rounded commanded
   location"); dwells not near a target, and positions visited fewer than twice in a
   direction when targets are inferred, are dropped and listed in ``ignored``;
7. runs are numbered per target and direction in time order.

The result is an ordinary points table, evaluated like any other. The format holds
linear and pendulum tests alike, because directions come from the motion, not from
the order of targets (a linear test needs its overrun, as ISO 230-2 asks, for the last
target's downward approach to be a move of its own).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import InputError
from .points import Points, make_points

MAGIC = "axiscal legacy time-series"

_COLUMN_SPELLINGS: dict[str, tuple[str, ...]] = {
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


@dataclass(frozen=True, slots=True)
class LegacyOptions:
    """How dwells are found; every field may also be set by a ``# key: value`` header line."""

    unit: str = "mm"
    channel: int = 2
    beam_sign: int = 1
    datum_mm: float = 0.0
    targets_mm: tuple[float, ...] | None = None
    target_resolution_mm: float = 1.0
    target_tolerance_mm: float = 0.25
    block_s: float = 0.1
    still_um: float = 2.0
    min_dwell_s: float = 1.0
    settle_s: float = 0.5
    tail_s: float = 0.2
    approach_um: float = 10.0
    pitch_baseline_mm: float | None = None
    yaw_baseline_mm: float | None = None


@dataclass(frozen=True, slots=True, eq=False)
class LegacyImport:
    points: Points
    options: LegacyOptions
    header: dict[str, str]
    samples: int
    dwells: int
    ignored: list[str] = field(default_factory=list)


# ---------------------------------------------------------------- reading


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
    has_time = bool(cols & set(_COLUMN_SPELLINGS["time_s"]))
    has_ch = bool(cols & (set(_COLUMN_SPELLINGS["ch2"]) | set(_COLUMN_SPELLINGS["ch1"])))
    return has_time and has_ch and "target_mm" not in cols


def _parse_header(lines: Sequence[str]) -> dict[str, str]:
    header: dict[str, str] = {}
    for line in lines:
        body = line.lstrip("#").strip()
        for sep in (":", "="):
            if sep in body:
                key, _, value = body.partition(sep)
                header[key.strip().lower().replace(" ", "_")] = value.strip()
                break
    return header


def options_from_header(header: Mapping[str, str], base: LegacyOptions | None = None, source: str = "") -> LegacyOptions:
    opts = base or LegacyOptions()
    values: dict[str, Any] = {}
    for name, fdef in LegacyOptions.__dataclass_fields__.items():
        if name not in header:
            continue
        text = header[name]
        try:
            if name == "unit":
                values[name] = _unit(text, source)
            elif name in ("channel", "beam_sign"):
                values[name] = int(float(text))
            elif name == "targets_mm":
                values[name] = tuple(float(x) for x in text.replace(";", ",").split(",") if x.strip())
            else:
                values[name] = float(text)
        except InputError:
            raise
        except ValueError:
            raise InputError(f"header line '{name}': cannot read {text!r}", source=source) from None
    out = _replace(opts, values)
    if out.channel not in (1, 2, 3):
        raise InputError(f"header line 'channel': {out.channel} is not 1, 2 or 3", source=source)
    if out.beam_sign not in (1, -1):
        raise InputError(f"header line 'beam_sign': {out.beam_sign} is not 1 or -1", source=source)
    return out


def _replace(opts: LegacyOptions, values: dict[str, Any]) -> LegacyOptions:
    from dataclasses import replace

    return replace(opts, **values)


def _unit(text: str, source: str) -> str:
    t = text.strip().lower().replace("µ", "u").replace("μ", "u")
    if t in ("mm", "millimetre", "millimeter"):
        return "mm"
    if t in ("um", "micrometre", "micrometer", "micron"):
        return "um"
    raise InputError(f"header line 'unit': {text!r} is neither mm nor µm", source=source)


def read_legacy(path: str | os.PathLike[str], options: LegacyOptions | None = None) -> LegacyImport:
    """Read a legacy time-series CSV and infer its points (see the module docstring)."""
    path = Path(path)
    source = str(path)
    try:
        with open(path, encoding="utf-8-sig") as fh:
            comments: list[str] = []
            skip = 0
            while True:
                pos_line = fh.readline()
                if not pos_line:
                    break
                if pos_line.startswith("#") or not pos_line.strip():
                    comments.append(pos_line)
                    skip += 1
                    continue
                break
    except FileNotFoundError:
        raise InputError("no such file", source=source) from None
    except UnicodeDecodeError:
        raise InputError("not a text (CSV) file", source=source) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", source=source) from None
    header = _parse_header(comments)
    opts = options_from_header(header, options, source)
    if not pos_line.strip():
        raise InputError("no column header and no samples", source=source)

    import polars as pl

    try:
        df = pl.read_csv(path, skip_rows=skip, infer_schema_length=10_000)
    except pl.exceptions.NoDataError:
        raise InputError("no samples", source=source) from None
    except pl.exceptions.ComputeError as exc:
        raise InputError(f"unreadable sample table ({str(exc).splitlines()[0]})", source=source) from None
    if df.height == 0:
        raise InputError("no samples", source=source)
    lowered = {c.strip().lower(): c for c in df.columns}
    cols: dict[str, np.ndarray] = {}
    unit_from_name: str | None = None
    for canon, spellings in _COLUMN_SPELLINGS.items():
        for s in spellings:
            if s in lowered:
                name = lowered[s]
                series = df.get_column(name)
                if not series.dtype.is_numeric():
                    series = series.cast(pl.Float64, strict=False)
                    bad = series.is_null() & df.get_column(name).is_not_null()
                    if bad.any():
                        i = int(bad.arg_max())  # type: ignore[arg-type]
                        raw = df.get_column(name)[i]
                        raise InputError(
                            f"line {skip + i + 2}, column '{name}': not a number ({raw!r})", source=source
                        )
                cols[canon] = series.cast(pl.Float64).to_numpy()
                if canon == f"ch{opts.channel}" and s.endswith(("_um", "_mm")):
                    unit_from_name = s[-2:]
                break
    if "time_s" not in cols:
        raise InputError(f"missing column 'time' (columns found: {', '.join(df.columns)})", source=source)
    ch = f"ch{opts.channel}"
    if ch not in cols:
        raise InputError(f"missing column '{ch}', the displacement observable (columns found: "
                         f"{', '.join(df.columns)})", source=source)
    for required in ("time_s", ch):
        bad = ~np.isfinite(cols[required])
        if bad.any():
            i = int(np.argmax(bad))
            raise InputError(f"line {skip + i + 2}, column '{required}': empty or not finite", source=source)
    if unit_from_name:
        opts = _replace(opts, {"unit": unit_from_name})
    return infer_points(cols, opts, source=source, header=header)


# ---------------------------------------------------------------- inference


def infer_points(columns: Mapping[str, np.ndarray], options: LegacyOptions | None = None, *, source: str = "",
                 header: dict[str, str] | None = None) -> LegacyImport:
    """Points from sample arrays: ``time_s`` and ``ch1``/``ch2``/``ch3`` in ``options.unit``,
    optional environment columns (``air_temp_c``, ``pressure_pa``, ``wavelength_nm`` ...).

    Also the entry for a samples store (daemon's ``samples.parquet``) that has no points.
    """
    opts = options or LegacyOptions()
    scale = 1.0 if opts.unit == "mm" else 1e-3
    t = np.asarray(columns["time_s"], dtype=np.float64)
    n = t.shape[0]
    if n < 4:
        raise InputError(f"only {n} samples", source=source)
    obs = np.asarray(columns[f"ch{opts.channel}"], dtype=np.float64)
    x = opts.datum_mm + opts.beam_sign * obs * scale
    dt = float(np.median(np.diff(t[:100_001])))
    if not dt > 0:
        raise InputError("time does not increase", source=source)
    b = max(2, int(round(opts.block_s / dt)))
    nb = n // b
    if nb < 2:
        raise InputError(f"only {n} samples: too short for a dwell of {opts.min_dwell_s} s", source=source)
    blocks = x[: nb * b].reshape(nb, b)
    bmin, bmax, bmean = blocks.min(axis=1), blocks.max(axis=1), blocks.mean(axis=1)
    tol = opts.still_um / 1000.0
    still = (bmax - bmin) < tol
    joined = np.zeros(nb, dtype=bool)
    joined[1:] = still[1:] & still[:-1] & (np.abs(np.diff(bmean)) < tol)
    # a dwell starts at a still block not joined to its predecessor
    starts = np.flatnonzero(still & ~joined)
    # run ends: next start or first non-still after start
    seg_id = np.cumsum(still & ~joined)
    seg_id[~still] = 0
    ends = np.zeros_like(starts)
    if starts.size:
        counts = np.bincount(seg_id, minlength=starts.size + 1)[1:]
        ends = starts + counts  # exclusive, in blocks
    ignored: list[str] = []
    rate = 1.0 / dt
    first_s = starts * b
    last_s = ends * b  # exclusive sample index
    duration = (last_s - first_s) * dt
    keep = duration >= opts.min_dwell_s
    # transient exclusion
    a = first_s + int(math.ceil(opts.settle_s * rate))
    z = last_s - int(math.ceil(opts.tail_s * rate))
    keep &= z > a
    has_prev = starts > 0
    dropped_start = keep & ~has_prev
    if dropped_start.any():
        ignored.append(f"dwell at t={t[first_s[dropped_start][0]]:.3f} s: at the start of the file, no approach move")
    keep &= has_prev
    starts, a, z = starts[keep], a[keep], z[keep]
    n_dwells = int(starts.size)
    if n_dwells == 0:
        raise InputError("no dwell found (is the time column in seconds and the unit right?)", source=source)

    value = _segment_means(x - x[0], a, z) + x[0]  # offset: keeps the sums exact to ~1e-12 mm
    up, moved = _approach_directions(bmean, starts, ends[keep], value, opts.approach_um / 1000.0)
    if not moved.all():
        for i in np.flatnonzero(~moved)[:5]:
            ignored.append(f"dwell at t={t[a[i]]:.3f} s: no move of {opts.approach_um:g} µm into it")
        starts, a, z, value, up = starts[moved], a[moved], z[moved], value[moved], up[moved]

    other: dict[str, np.ndarray] = {}
    for name in ("ch1", "ch2", "ch3"):
        if name in columns:
            v = np.asarray(columns[name], dtype=np.float64) * scale * opts.beam_sign
            other[f"{name}_mm"] = _segment_means(v, a, z)
    for name in ("air_temp_c", "pressure_pa", "wavelength_nm", "humidity_pct", "material_temp_c"):
        if name in columns:
            other[name] = _segment_means(np.asarray(columns[name], dtype=np.float64), a, z)
    other["time_s"] = t[a]

    target, ok = _assign_targets(value, up, opts, ignored, t[a])
    idx = np.flatnonzero(ok)
    if idx.size == 0:
        raise InputError("no dwell matches a target", source=source)
    target, up, value = target[idx], up[idx], value[idx]
    extra = {k: v[idx] for k, v in other.items()}
    run = _runs(target, up)
    pts = make_points(target, run, up, (value - target) * 1000.0, extra, source=source)
    return LegacyImport(pts, opts, dict(header or {}), n, n_dwells, ignored)


def _approach_directions(bmean: np.ndarray, starts: np.ndarray, ends: np.ndarray, value: np.ndarray,
                         threshold_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """Direction of the move into each dwell: the side of the last block before it (after
    the previous dwell) that lies more than ``threshold_mm`` away — so the settling
    oscillation just before a dwell does not decide the direction."""
    up = np.zeros(starts.size, dtype=bool)
    moved = np.zeros(starts.size, dtype=bool)
    for k in range(starts.size):
        lo = int(ends[k - 1]) if k else 0
        seg = bmean[lo:int(starts[k])] - value[k]
        far = np.flatnonzero(np.abs(seg) > threshold_mm)
        if far.size:
            moved[k] = True
            up[k] = seg[far[-1]] < 0
    return up, moved


def _segment_means(v: np.ndarray, a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Mean of ``v[a_k:z_k]`` per dwell (ordered, non-overlapping), NaN-aware, one pass."""
    idx = np.empty(2 * a.size, dtype=np.int64)
    idx[0::2], idx[1::2] = a, z
    if idx[-1] >= v.size:  # reduceat cannot take the end index; drop it, the last slice runs to the end
        sums = np.add.reduceat(v, idx[:-1])[0::2]
    else:
        sums = np.add.reduceat(v, idx)[0::2]
    out = sums / (z - a)
    for k in np.flatnonzero(~np.isfinite(out)):
        seg = v[a[k]:z[k]]
        ok = np.isfinite(seg)
        out[k] = float(seg[ok].mean()) if ok.any() else np.nan
    return out


def _assign_targets(value: np.ndarray, up: np.ndarray, opts: LegacyOptions, ignored: list[str],
                    times: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if opts.targets_mm:
        targets = np.sort(np.asarray(opts.targets_mm, dtype=np.float64))
        k = np.clip(np.searchsorted(targets, value), 1, targets.size - 1) if targets.size > 1 else np.zeros(
            value.size, dtype=np.int64)
        if targets.size > 1:
            left = targets[k - 1]
            right = targets[k]
            nearest = np.where(np.abs(value - left) <= np.abs(value - right), left, right)
        else:
            nearest = np.full(value.size, targets[0])
        ok = np.abs(value - nearest) <= opts.target_tolerance_mm
        for i in np.flatnonzero(~ok)[:5]:
            ignored.append(f"dwell at t={times[i]:.3f} s, {value[i]:.4f} mm: not near a target")
        return nearest, ok
    res = opts.target_resolution_mm
    target = np.round(value / res) * res
    target = np.round(target, 9)
    ok = np.ones(value.size, dtype=bool)
    uniq, inv = np.unique(target, return_inverse=True)
    for d in (True, False):
        sel = up == d
        if not sel.any():
            continue
        cnt = np.bincount(inv[sel], minlength=uniq.size)
        rare = (cnt > 0) & (cnt < 2)
        for u in np.flatnonzero(rare):
            hit = sel & (inv == u)
            ok &= ~hit
            ignored.append(f"position {uniq[u]:g} mm visited once {'up' if d else 'down'}: not a target")
    # a position visited only in one direction while the test is bidirectional is an overrun point
    if up[ok].any() and (~up[ok]).any():
        for u in range(uniq.size):
            here = ok & (inv == u)
            if here.any() and (up[here].all() or (~up[here]).all()):
                ok &= ~here
                ignored.append(f"position {uniq[u]:g} mm approached from one side only: taken for an overrun point")
    return target, ok


def _runs(target: np.ndarray, up: np.ndarray) -> np.ndarray:
    """Run number 1.. per (target, direction) in time order (input order is time order)."""
    key = np.unique(target, return_inverse=True)[1].reshape(-1) * 2 + up.astype(np.int64)
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    first = np.concatenate(([True], sorted_key[1:] != sorted_key[:-1]))
    group_start = np.maximum.accumulate(np.where(first, np.arange(key.size), 0))
    run = np.empty(key.size, dtype=np.int64)
    run[order] = np.arange(key.size) - group_start + 1
    return run


# ---------------------------------------------------------------- writing (examples, tests)


@dataclass(frozen=True, slots=True)
class Capture:
    """One approach to synthesise: the axis goes to ``target_mm + deviation_um`` from the
    side given by ``up`` and dwells there."""

    target_mm: float
    up: bool
    deviation_um: float
    pitch_urad: float = 0.0
    yaw_urad: float = 0.0


def synthesize_samples(captures: Sequence[Capture], *, rate_hz: float = 20.0, dwell_s: float = 4.0,
                       velocity_mm_s: float = 50.0, overrun_mm: float = 2.0, noise_um: float = 0.05,
                       settle_amplitude_um: float = 3.0, baseline_mm: float = 25.0, start_mm: float | None = None,
                       temperature_c: float = 20.14, pressure_pa: float = 98608.0, seed: int = 0
                       ) -> dict[str, np.ndarray]:
    """A deterministic time series of the captures in order, with smooth (cosine) moves,
    an overrun reversal when the approach side requires one, a decaying settling
    oscillation at the start of every dwell and white noise — a stand-in for a real export.

    Returns ``time_s, ch1, ch2, ch3`` (mm, relative to datum 0) and environment columns.
    """
    rng = np.random.default_rng(seed)
    dt = 1.0 / rate_hz
    pieces: list[np.ndarray] = []
    pitch_pieces: list[np.ndarray] = []
    yaw_pieces: list[np.ndarray] = []
    pos = captures[0].target_mm - overrun_mm if start_mm is None else start_mm
    # hold still briefly at the start
    pieces.append(np.full(int(rate_hz * 0.5), pos))
    pitch_pieces.append(np.zeros(int(rate_hz * 0.5)))
    yaw_pieces.append(np.zeros(int(rate_hz * 0.5)))
    pitch_now = yaw_now = 0.0

    def move(to: float) -> None:
        nonlocal pos
        dist = abs(to - pos)
        dur = max(dist / velocity_mm_s * 1.6, 4 * dt)
        k = max(2, int(round(dur * rate_hz)))
        s = (1 - np.cos(np.linspace(0, np.pi, k, endpoint=False)[1:])) / 2
        pieces.append(pos + (to - pos) * s)
        pitch_pieces.append(np.full(k - 1, pitch_now))
        yaw_pieces.append(np.full(k - 1, yaw_now))
        pos = to

    for c in captures:
        actual = c.target_mm + c.deviation_um / 1000.0
        run_in = actual - pos if c.up else pos - actual
        if run_in < overrun_mm:  # not enough travel from the right side: go out to the overrun first
            move(actual - overrun_mm if c.up else actual + overrun_mm)
            pieces.append(np.full(2, pos))  # the reversal: a stop too short to be a dwell
            pitch_pieces.append(np.full(2, pitch_now))
            yaw_pieces.append(np.full(2, yaw_now))
        move(actual)
        pitch_now, yaw_now = c.pitch_urad, c.yaw_urad
        k = int(round(dwell_s * rate_hz))
        tt = np.arange(k) * dt
        sign = -1.0 if c.up else 1.0
        ring = sign * settle_amplitude_um * np.exp(-tt / 0.12) * np.cos(2 * np.pi * 6.0 * tt) / 1000.0
        pieces.append(actual + ring)
        pitch_pieces.append(np.full(k, pitch_now))
        yaw_pieces.append(np.full(k, yaw_now))
    move(captures[-1].target_mm + (overrun_mm if captures[-1].up else -overrun_mm))
    pieces.append(np.full(int(rate_hz * 0.5), pos))
    pitch_pieces.append(np.full(int(rate_hz * 0.5), pitch_now))
    yaw_pieces.append(np.full(int(rate_hz * 0.5), yaw_now))

    ch2 = np.concatenate(pieces)
    n = ch2.size
    ch2 = ch2 + rng.normal(0.0, noise_um / 1000.0, n)
    pitch = np.concatenate(pitch_pieces) * 1e-6
    yaw = np.concatenate(yaw_pieces) * 1e-6
    ch1 = ch2 + pitch * baseline_mm + rng.normal(0.0, noise_um / 1000.0, n)
    ch3 = ch2 + yaw * baseline_mm + rng.normal(0.0, noise_um / 1000.0, n)
    t = np.arange(n) * dt
    temp = temperature_c + 0.01 * np.sin(t / max(t[-1], 1.0) * np.pi) + rng.normal(0, 0.001, n)
    pres = pressure_pa + 3.0 * np.sin(t / max(t[-1], 1.0) * 2 * np.pi) + rng.normal(0, 0.3, n)
    wave = np.full(n, 632.9908)
    return {"time_s": t, "ch1": ch1, "ch2": ch2, "ch3": ch3, "air_temp_c": temp, "pressure_pa": pres,
            "wavelength_nm": wave}


def write_legacy(path: str | os.PathLike[str], samples: Mapping[str, np.ndarray], header: Mapping[str, Any],
                 unit: str = "mm") -> None:
    """Write samples (channels in mm) as a legacy export; ``unit='um'`` writes µm."""
    scale = 1.0 if unit == "mm" else 1000.0
    head = [f"# {MAGIC} v1", f"# unit: {unit}"] + [f"# {k}: {v}" for k, v in header.items() if k != "unit"]
    names = ["time_s", "ch1", "ch2", "ch3", "temperature_c", "pressure_pa", "wavelength_nm"]
    src = ["time_s", "ch1", "ch2", "ch3", "air_temp_c", "pressure_pa", "wavelength_nm"]
    fmts = ["%.4f"] + (["%.7f"] * 3 if unit == "mm" else ["%.4f"] * 3) + ["%.4f", "%.2f", "%.5f"]
    data = np.column_stack([samples[s] * (scale if s.startswith("ch") else 1.0) for s in src])
    with open(path, "w", encoding="utf-8", newline="\n") as fh:
        fh.write("\n".join(head) + "\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt=fmts)
