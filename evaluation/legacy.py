"""Import of the seed's time-series export (seed §5.4) and the file format we define for it.

File format (CSV, UTF-8): ``#`` header lines of ``key: value``, then one header row of
column names and one row per interferometer sample::

    # axiscal legacy time-series v1
    # unit: mm                      displacement unit of ch1..ch3: mm or um (µm)
    # channel: 2                    the displacement observable (seed: the centre beam)
    # beam_sign: 1                  -1 when the reading falls as the axis moves up
    # datum_mm: 10                  axis position where the interferometer was zeroed
    # targets_mm: 10,27,44          optional: the nominal targets
    # ignore_mm: 75                 optional: positions whose dwells are not measurements
    # target_resolution_mm: 1       without targets: dwell positions are rounded to this
    # pitch_baseline_mm: 25         optional, for pitch/yaw from the three beams
    # yaw_baseline_mm: 25
    time_s,ch1,ch2,ch3,temperature_c,pressure_pa,wavelength_nm
    0.00,0.0000012,0.0000000,-0.0000008,20.13,98610.0,632.9908
    ...

Separator, decimal mark and BOM are found from the content (:mod:`.csvdialect`: a German
Excel's ``;`` and decimal comma read like ``,`` and ``.``; in such a file a list header
line is separated by ``;``: ``targets_mm: 10,5;27``). Column names are matched
case-insensitively; ``time``, ``ch1_mm``/``ch1_um``, ``air_temp_c``, ``pressure`` and the
like are accepted; a unit in channel column names (``ch2_um``) is taken when the header
has no ``unit`` line, and refused when it disagrees with that line or with another
channel's name (mixed units); a column named twice is refused. Only ``time`` and the
observable channel are required. The unit may also be written ``# unit = µm``.

Inference (vectorised, ~1 s per 10 M samples after reading):

1. position = datum + beam_sign · reading (mm);
2. dwells are found with thresholds taken from the measured noise and sample rate
   (:mod:`.dwells`; ``still_um`` and ``approach_um`` are the lower bounds), and stated in
   the output; a reading that never moves (a stuck axis, the wrong channel) is refused;
3. still stretches shorter than ``min_dwell_s`` are stops, not dwells (the reversals at
   the overrun points); they are counted, and listed from half ``min_dwell_s`` on;
4. transients are excluded: the first ``settle_s`` and the last ``tail_s`` of every
   dwell do not count; the captured value is the mean of the rest (also of the other
   channels and of the environment columns);
5. the approach direction is the side the axis came from: the last block before the
   dwell (and after the previous one) that lies more than the approach threshold away
   from the dwell's value — the settling ring right before a dwell does not count; the
   dwell at the very start of the file has no approach and is listed in ``ignored``;
6. the target is the nearest of ``targets_mm`` (within ``target_tolerance_mm``), or,
   without targets, the dwell positions are grouped (closer than the tolerance) and each
   group takes its own point of the ``target_resolution_mm`` grid (the seed's "rounded
   commanded location"). Every dwell becomes a point or is listed in ``ignored`` with its
   time span and reason (at an ``ignore_mm`` position; with inferred targets a position
   approached from one side only beyond the two-way targets, taken for an overrun stop).
   The import is refused, naming the dwell (time span, position) and why, when a dwell
   is not within the tolerance of a target, two groups round to one grid point, a group
   lies off the grid, a one-sided position lies between two-way targets, a position has
   a single dwell while the others have more, or a given target has no dwell at all;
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

from dataclasses import replace as _dc_replace

from .csvdialect import check_unique, header_fields, not_text_reason, read_sample, sniff
from .dwells import Detection, find_dwells, part_means
from .errors import InputError
from .legacyformat import COLUMN_SPELLINGS as _COLUMN_SPELLINGS
from .legacyformat import MAGIC, is_legacy_file  # noqa: F401 (re-exported: the reader's public names)
from .plausible import check_points
from .points import MAX_DEVIATION_UM, Points, make_points

@dataclass(frozen=True, slots=True)
class LegacyOptions:
    """How dwells are found; every field may also be set by a ``# key: value`` header line."""

    unit: str = "mm"
    channel: int = 2
    beam_sign: int = 1
    datum_mm: float = 0.0
    targets_mm: tuple[float, ...] | None = None
    ignore_mm: tuple[float, ...] | None = None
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


@dataclass(frozen=True, slots=True)
class Dwell:
    """A dwell that is not a point: its time span (s), position (mm) and why. ``kind`` is
    ``dwell`` (counted in ``LegacyImport.dwells``) or ``stop`` (still, but shorter than
    ``min_dwell_s``: listed from half of it on, not counted as a dwell)."""

    t_start_s: float
    t_end_s: float
    position_mm: float
    reason: str
    kind: str = "dwell"

    def describe(self) -> str:
        return f"{self.kind} {self.t_start_s:.2f}–{self.t_end_s:.2f} s at {self.position_mm:.4f} mm: {self.reason}"

    def as_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "t_start_s": self.t_start_s, "t_end_s": self.t_end_s,
                "position_mm": self.position_mm, "reason": self.reason}


@dataclass(frozen=True, slots=True, eq=False)
class LegacyImport:
    """``dwells`` counts every dwell found; each is a point or in ``ignored`` (text, with its
    time span) / ``ignored_dwells`` (the same as records); ``detection`` states the thresholds."""

    points: Points
    options: LegacyOptions
    header: dict[str, str]
    samples: int
    dwells: int
    ignored: list[str] = field(default_factory=list)
    detection: Detection | None = None
    ignored_dwells: list[Dwell] = field(default_factory=list)


# ---------------------------------------------------------------- reading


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


def options_from_header(header: Mapping[str, str], base: LegacyOptions | None = None, source: str = "",
                        decimal: str = ".") -> LegacyOptions:
    """Options from ``# key: value`` lines over ``base``. In a decimal-comma file a list is
    separated by ``;`` (``10,5;27``) when it has one, else by ``,``."""
    opts = base or LegacyOptions()

    def num(text: str) -> float:
        try:
            return float(text)
        except ValueError:
            if decimal == ",":
                return float(text.strip().replace(",", "."))
            raise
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
            elif name in ("targets_mm", "ignore_mm"):
                sep = ";" if ";" in text or decimal != "," else ","
                items = text.split(sep) if decimal == "," else text.replace(";", ",").split(",")
                values[name] = tuple(num(x) for x in items if x.strip())
            else:
                values[name] = num(text)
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


def read_legacy(path: str | os.PathLike[str], options: LegacyOptions | None = None, *,
                separator: str | None = None, decimal: str | None = None,
                max_deviation_um: float = MAX_DEVIATION_UM) -> LegacyImport:
    """Read a legacy time-series CSV and infer its points (see the module docstring).

    ``separator``/``decimal`` override the detection by content (:mod:`.csvdialect`);
    ``max_deviation_um`` bounds |dwell − target| (:mod:`.plausible`).
    """
    path = Path(path)
    source = str(path)
    try:
        text, bom = read_sample(path)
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
        raise InputError(not_text_reason(path), source=source) from None
    except OSError as exc:
        raise InputError(f"cannot read ({exc.strerror or exc})", source=source) from None
    if not pos_line.strip():
        raise InputError("no column header and no samples", source=source)
    table_lines = text.splitlines()[skip:]
    dialect = sniff(table_lines, bom=bom, separator=separator, decimal=decimal, source=source)
    names = header_fields(table_lines[0], dialect.separator)
    check_unique(names, source)
    header = _parse_header(comments)
    opts = options_from_header(header, options, source, decimal=dialect.decimal)

    import polars as pl

    try:
        df = pl.read_csv(path, skip_rows=skip, infer_schema_length=10_000, separator=dialect.separator,
                         decimal_comma=dialect.decimal == ",")
    except pl.exceptions.NoDataError:
        raise InputError("no samples", source=source) from None
    except pl.exceptions.ComputeError as exc:
        raise InputError(f"unreadable sample table ({str(exc).splitlines()[0]})", source=source) from None
    if df.height == 0:
        raise InputError("no samples", source=source)
    lowered = {c.strip().lower(): c for c in df.columns}
    cols: dict[str, np.ndarray] = {}
    units: dict[str, str] = {}  # channel -> unit its column name states
    for canon, spellings in _COLUMN_SPELLINGS.items():
        for s in [s for s in spellings if s in lowered][:1]:  # the first spelling wins (time_s over timestamp)
            name = lowered[s]
            series = df.get_column(name)
            if not series.dtype.is_numeric():
                series = series.cast(pl.Float64, strict=False)
                bad = series.is_null() & df.get_column(name).is_not_null()
                if bad.any():
                    i = int(bad.arg_max())  # type: ignore[arg-type]
                    raw = df.get_column(name)[i]
                    hint = "; a decimal comma? give --decimal ," if dialect.decimal == "." and "," in str(raw) else ""
                    raise InputError(
                        f"line {skip + i + 2}, column '{name}': not a number ({raw!r}{hint})", source=source
                    )
            cols[canon] = series.cast(pl.Float64).to_numpy()
            if canon.startswith("ch") and s.endswith(("_um", "_mm")):
                units[canon] = s[-2:]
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
    opts = _channel_unit(opts, units, "unit" in header, source)
    read_as = {"format": "legacy", **dialect.as_dict(), "read_as": dialect.describe()}
    return infer_points(cols, opts, source=source, header=header, max_deviation_um=max_deviation_um,
                        read_as=read_as)


def _channel_unit(opts: LegacyOptions, units: Mapping[str, str], header_says: bool, source: str) -> LegacyOptions:
    """One unit for all channels: column names that disagree with each other or with the
    ``unit`` header line are refused (mixed units), a unit only in the names is taken."""
    named = set(units.values())
    if len(named) > 1:
        listing = ", ".join(f"ch{c[-1]}_{u}" for c, u in sorted(units.items()))
        raise InputError(f"channel columns in mixed units ({listing}): give all channels in one unit",
                         source=source)
    if named:
        unit = named.pop()
        if header_says and unit != opts.unit:
            raise InputError(f"header line 'unit: {opts.unit}' but a column name says {unit}: mixed units, make them "
                             f"agree", source=source)
        return _replace(opts, {"unit": unit})
    return opts


# ---------------------------------------------------------------- inference


def infer_points(columns: Mapping[str, np.ndarray], options: LegacyOptions | None = None, *, source: str = "",
                 header: dict[str, str] | None = None, max_deviation_um: float = MAX_DEVIATION_UM,
                 read_as: Mapping[str, Any] | None = None) -> LegacyImport:
    """Points from sample arrays: ``time_s`` and ``ch1``/``ch2``/``ch3`` in ``options.unit``,
    optional environment columns (``air_temp_c``, ``pressure_pa``, ``wavelength_nm`` ...).

    Also the entry for a samples store (daemon's ``samples.parquet``) that has no points.
    Every dwell becomes a point or an entry of ``ignored`` (with its time span and reason);
    a dwell neither a target nor explained as something else is refused (:class:`InputError`).
    """
    opts = options or LegacyOptions()
    scale = 1.0 if opts.unit == "mm" else 1e-3
    t = np.asarray(columns["time_s"], dtype=np.float64)
    n = t.shape[0]
    if n < 4:
        raise InputError(f"only {n} samples", source=source)
    obs = np.asarray(columns[f"ch{opts.channel}"], dtype=np.float64)
    x = opts.datum_mm + opts.beam_sign * obs * scale
    if opts.unit == "um" and np.ptp(x) < opts.approach_um / 1000 <= np.ptp(obs):  # as mm it moves
        raise InputError(f"the reading spans only {np.ptp(obs):.4g} µm, as {np.ptp(obs):.4g} mm it would be a test: "
                         f"the readings are in mm? set the header line 'unit: mm'", source=source)
    seg = find_dwells(t, x, block_s=opts.block_s, still_um=opts.still_um, min_dwell_s=opts.min_dwell_s,
                      approach_um=opts.approach_um, source=source)
    rate = seg.detection.rate_hz
    settle = int(math.ceil(opts.settle_s * rate))
    tail = int(math.ceil(opts.tail_s * rate))
    span = [(float(t[a]), float(t[min(z, n) - 1])) for a, z in zip(seg.start, seg.end, strict=True)]
    value = part_means(x - x[0], seg.parts, settle, tail) + x[0]  # offset keeps the sums exact to ~1e-12 mm
    ignored: list[Dwell] = []
    keep = np.ones(len(seg.parts), dtype=bool)
    for k in range(len(seg.parts)):
        pos = float(np.nanmean(x[seg.start[k]:seg.end[k]])) if not np.isfinite(value[k]) else float(value[k])
        if not np.isfinite(value[k]):
            ignored.append(Dwell(*span[k], pos, f"too short once the first {opts.settle_s:g} s and the last "
                                                f"{opts.tail_s:g} s are left out"))
            keep[k] = False
        elif not seg.moved[k]:
            where = "at the start of the file" if k == 0 else "after no move"
            ignored.append(Dwell(*span[k], pos, f"{where}, no approach move of "
                                                f"{seg.detection.approach_um:.3g} µm into it"))
            keep[k] = False
    min_half = 0.5 * opts.min_dwell_s
    for a, z in seg.short:
        if (z - a) / rate >= min_half:
            where = "at the start of the record, " if a == 0 else "at the end of the record, " if z >= n else ""
            why = ": recording stopped during a dwell?" if z >= n and a > 0 else ""
            ignored.append(Dwell(float(t[a]), float(t[z - 1]), float(x[a:z].mean()),
                                 f"{where}still for {(z - a) / rate:.2f} s only, less than min_dwell_s "
                                 f"{opts.min_dwell_s:g} s{why}", kind="stop"))
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        raise InputError(f"no dwell with an approach move: {'; '.join(d.describe() for d in ignored[:3])}",
                         source=source)
    value, up = value[idx], seg.up[idx]
    spans = [span[i] for i in idx]
    a_idx = np.array([p[0][0] + settle for p in (seg.parts[i] for i in idx)], dtype=np.int64)

    target, ok = _assign_targets(value, up, spans, opts, ignored, source)
    other: dict[str, np.ndarray] = {}
    parts = [seg.parts[i] for i in idx]
    for name in ("ch1", "ch2", "ch3"):
        if name in columns:
            v = np.asarray(columns[name], dtype=np.float64) * scale * opts.beam_sign
            other[f"{name}_mm"] = part_means(v, parts, settle, tail)
    for name in ("air_temp_c", "pressure_pa", "wavelength_nm", "humidity_pct", "material_temp_c"):
        if name in columns:
            other[name] = part_means(np.asarray(columns[name], dtype=np.float64), parts, settle, tail)
    other["time_s"] = t[np.minimum(a_idx, n - 1)]
    sel = np.flatnonzero(ok)
    if sel.size == 0:
        raise InputError(f"no dwell left for a point: {'; '.join(d.describe() for d in ignored[:3])}", source=source)
    target, up, value = target[sel], up[sel], value[sel]
    extra = {k: v[sel] for k, v in other.items()}
    run = _runs(target, up)
    pts = make_points(target, run, up, (value - target) * 1000.0, extra, source=source)
    pts = _dc_replace(pts, read_as=dict(read_as or {"format": "samples"}))
    dwell_where = [f"dwell {spans[i][0]:.2f}–{spans[i][1]:.2f} s" for i in sel]
    check_points(pts, max_deviation_um=max_deviation_um, where=lambda i: dwell_where[i], reading=f"ch{opts.channel}")
    ignored.sort(key=lambda d: d.t_start_s)
    n_ignored = sum(d.kind == "dwell" for d in ignored)
    if len(pts) + n_ignored != len(seg.parts):  # the promise of this module: no dwell lost silently
        raise RuntimeError(f"{len(seg.parts)} dwells but {len(pts)} points and {n_ignored} ignored")
    return LegacyImport(pts, opts, dict(header or {}), n, len(seg.parts), [d.describe() for d in ignored],
                        seg.detection, ignored)


def _assign_targets(value: np.ndarray, up: np.ndarray, spans: Sequence[tuple[float, float]], opts: LegacyOptions,
                    ignored: list[Dwell], source: str) -> tuple[np.ndarray, np.ndarray]:
    """Nominal target of each dwell; ``ok`` False for the dwells put in ``ignored``.

    Raises :class:`InputError` naming the dwell when a dwell is neither near a target nor
    an explained non-target (``ignore_mm``; with inferred targets also an overrun stop),
    and when a given target gets no dwell at all.
    """
    tol = opts.target_tolerance_mm
    ok = np.ones(value.size, dtype=bool)

    def dwell(i: int) -> str:
        return f"dwell {spans[i][0]:.2f}–{spans[i][1]:.2f} s at {value[i]:.4f} mm"

    if opts.ignore_mm:
        stops = np.asarray(opts.ignore_mm, dtype=np.float64)
        for i in range(value.size):
            near = np.abs(stops - value[i]) <= tol
            if near.any():
                ok[i] = False
                ignored.append(Dwell(*spans[i], float(value[i]),
                                     f"at {stops[near][0]:g} mm, a position listed in ignore_mm"))
    unit = _unit_hint(value)
    if opts.targets_mm:
        targets = np.sort(np.asarray(opts.targets_mm, dtype=np.float64))
        k = np.abs(value[:, None] - targets[None, :]).argmin(axis=1)
        nearest = targets[k]
        far = ok & (np.abs(value - nearest) > tol)
        if far.any():
            i = int(np.argmax(far))
            d = float(value[i] - nearest[i])
            more = int(far.sum()) - 1
            fix = _reading_hint(value, targets, opts) or unit.lstrip("; ") or (f"a {abs(d):.3f} mm error? raise target_tolerance_mm (header line)" if abs(d) < 5 * max(tol, 1)
                           else "a stop that is not a target? list it in the header line 'ignore_mm', or add it to "
                                "'targets_mm'")
            raise InputError(f"{dwell(i)} is {d:+.3f} mm from the nearest target {nearest[i]:g} mm (target_tolerance_mm "
                             f"{tol:g}){f', and {more} more dwells' if more else ''}: {fix}", source=source)
        missing = [x for x in targets if not (ok & (nearest == x)).any()]
        if missing:
            raise InputError(f"target {missing[0]:g} mm of targets_mm has no dwell within {tol:g} mm"
                             f"{f' ({len(missing) - 1} more targets neither)' if len(missing) > 1 else ''}: "
                             f"not visited, or its dwells were not still (see the thresholds with a longer "
                             f"record), or it is not in this test", source=source)
        return nearest, ok
    return _infer_grid(value, up, spans, opts, ok, ignored, dwell, unit, source)


def _infer_grid(value: np.ndarray, up: np.ndarray, spans: Sequence[tuple[float, float]], opts: LegacyOptions,
                ok: np.ndarray, ignored: list[Dwell], dwell: Any, unit: str, source: str
                ) -> tuple[np.ndarray, np.ndarray]:
    """Targets without ``targets_mm``: dwells closer than ``target_tolerance_mm`` (chained) are
    one position; each position must lie within the tolerance of a ``target_resolution_mm``
    grid point of its own (the seed's "rounded commanded location")."""
    tol, res = opts.target_tolerance_mm, opts.target_resolution_mm
    idx = np.flatnonzero(ok)
    order = idx[np.argsort(value[idx], kind="stable")]
    cluster = np.full(value.size, -1, dtype=np.int64)
    if order.size:
        cluster[order] = np.concatenate(([0], np.cumsum(np.diff(value[order]) > tol)))
    n_cl = int(cluster.max()) + 1
    nominal = np.zeros(n_cl)
    for c in range(n_cl):
        members = np.flatnonzero(cluster == c)
        v = value[members]
        first = int(members[np.argmin([spans[i][0] for i in members])])
        if np.ptp(v) > tol:
            raise InputError(f"dwells from {v.min():.4f} to {v.max():.4f} mm (first: {dwell(first)}) do not separate "
                             f"into targets {tol:g} mm apart: give 'targets_mm'{unit}", source=source)
        centre = float(np.median(v))
        g = float(np.round(centre / res) * res)
        if abs(centre - g) > tol:
            raise InputError(f"{len(v)} dwells at {centre:.4f} mm (first: {dwell(first)}) are {centre - g:+.3f} mm "
                             f"from the nearest {res:g} mm grid position {g:g} mm (target_tolerance_mm {tol:g}): give "
                             f"'targets_mm', or 'target_resolution_mm' for a finer grid{unit}", source=source)
        nominal[c] = round(g, 9)
        if c and nominal[c] == nominal[c - 1]:
            raise InputError(f"dwells at {float(np.median(value[cluster == c - 1])):.4f} and {centre:.4f} mm round to "
                             f"the same target {g:g} mm on the {res:g} mm grid: give 'target_resolution_mm' "
                             f"(e.g. {abs(centre - float(np.median(value[cluster == c - 1]))):.3g}) or 'targets_mm'",
                             source=source)
    target = np.where(cluster >= 0, nominal[np.maximum(cluster, 0)], np.nan)
    both = bool(up[ok].any() and (~up[ok]).any())
    if both:
        two_sided = [c for c in range(n_cl) if up[cluster == c].any() and (~up[cluster == c]).any()]
        lo = min(nominal[c] for c in two_sided) if two_sided else math.inf
        hi = max(nominal[c] for c in two_sided) if two_sided else -math.inf
        for c in range(n_cl):
            if c in two_sided:
                continue
            members = np.flatnonzero(cluster == c)
            side = "upward" if up[members[0]] else "downward"
            if lo <= nominal[c] <= hi:
                raise InputError(f"{len(members)} dwells at {nominal[c]:g} mm (first: {dwell(int(members[0]))}) are "
                                 f"approached only {side} in a bidirectional test: not a target of it? list it in "
                                 f"'ignore_mm', or give 'targets_mm'", source=source)
            for i in members:
                ok[i] = False
                ignored.append(Dwell(*spans[i], float(value[i]), f"approached only {side}, beyond the two-way "
                                                                  f"targets: taken for an overrun stop"))
    counts = [int(np.sum(ok & (cluster == c) & (up == d))) for c in range(n_cl) for d in (True, False)]
    typical = float(np.median([c for c in counts if c])) if any(counts) else 0
    for c in range(n_cl):
        for d in (True, False):
            members = np.flatnonzero(ok & (cluster == c) & (up == d))
            if members.size == 1 and typical >= 2:
                raise InputError(f"the only {'upward' if d else 'downward'} dwell at {nominal[c]:g} mm "
                                 f"({dwell(int(members[0]))}), other targets have {typical:g}: a stray stop? list it "
                                 f"in 'ignore_mm', or give 'targets_mm'", source=source)
    return target, ok


def _reading_hint(value: np.ndarray, targets: np.ndarray, opts: LegacyOptions) -> str:
    """The fix when most dwells are off every target but all would be on one with the other sign or unit."""
    tol, datum = opts.target_tolerance_mm, opts.datum_mm

    def hits(v: np.ndarray) -> np.ndarray:
        return np.abs(v[:, None] - targets[None, :]).min(axis=1) <= tol

    if hits(value).mean() >= 0.5:
        return ""
    if hits(2 * datum - value).all():
        return f"the reading falls as the axis moves up: set the header line 'beam_sign: {-opts.beam_sign}'"
    for factor, unit in ((1e-3, "um"), (1e3, "mm")):
        if unit != opts.unit and hits(datum + (value - datum) * factor).all():
            return f"the readings are in {'µm' if unit == 'um' else 'mm'}: set the header line 'unit: {unit}'"
    return ""


def _unit_hint(value: np.ndarray) -> str:
    """A hint when the dwell positions span more than any axis this cell calibrates (readings in µm read as mm)."""
    if value.size and float(np.ptp(value)) > 10_000:
        return f"; the dwells span {float(np.ptp(value)) / 1000:.3g} m: readings in µm? set the header line 'unit: um'"
    return ""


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
