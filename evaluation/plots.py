"""The certificate's plots (seed §5.4.2), drawn with matplotlib's Agg canvas into PNG files.

Deterministic on purpose: fixed size and DPI, no timestamps or software tag in the PNG
metadata, the same numbers (formatted by :mod:`.report.format`) as the tables — so a
plot regenerated years later from the stored Parquet is the same file. Figures are made
with :class:`matplotlib.figure.Figure` (no pyplot): no global state, safe in a worker.

Kinds (``ReportMeta.plots`` / ``axiscal report --plots``):

``bidirectional``  x̄↑, x̄↓ and x̄ per target with the shaded x̄ ± 2s bands, annotated
                   with A, E, M, R and B (the unidirectional figures for a one-way test)
``directional``    forward and backward runs side by side: every run, the mean, x̄ ± 2s
``runs``           every run and direction as its own curve
``angles``         pitch and yaw along the travel (needs angle data)
``environment``    air/material temperature and air pressure over the time of the test

Sign convention (ISO 230-2:2014, as :mod:`.iso230_2`): x_ij = P_ij − P_i (µm), the actual
minus the target position; x̄ᵢ↑/x̄ᵢ↓ its mean per target and direction (↑ forward, ↓ backward),
B̄ signed x̄↑ − x̄↓; the figures' symbols and clauses are those of :mod:`axiscal.schemas.metrics`.
Angles are µrad with :mod:`.angles`' signs; time is minutes since the start of the test.

Speed (issue 16 goal 3): a worker draws certificate after certificate with the same layout,
so each kind's figure is built once per layout (:class:`_Layout`: which directions, runs,
curves) and kept (:data:`_KEEP` layouts per process); a certificate only replaces the
curves' data (``Line2D.set_data``, ``FillBetweenPolyCollection.set_data``), the texts and
the limits (``Axes.relim`` + ``autoscale_view``: matplotlib's own autoscaling, as for a new
figure), then draws. The tick marks and grid lines are one artist per axis at the places
matplotlib's ``AutoLocator`` gives (:class:`_Ticks`), the legends are drawn once per layout
and their pixels put back (:class:`_Layout`), and texts come from kept glyph bitmaps
(:mod:`.plottext`) — pixel for pixel what matplotlib draws without them (tests). A figure is always built with placeholder data and then updated, so
the first certificate of a layout and the hundredth go through the same code: the same
bytes (tests/evaluation/test_plots_reuse.py). Labels are plain Unicode (x̄ᵢ↑, µm, °C),
not mathtext: its parser was a quarter of the drawing. The PNG is written by
:func:`encode_png` (filter None, zlib level 1), which is what PIL's level 1 spent most of
its time choosing filters to beat, and does not.
"""

from __future__ import annotations

import os
import struct
import threading
import zlib
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from axiscal.schemas.metrics import ENVIRONMENT, ISO_METRICS, plain

from .analysis import Analysis

PLOT_KINDS = ("bidirectional", "directional", "runs", "angles", "environment")
PLOT_FILES = {kind: f"plot-{kind}.png" for kind in PLOT_KINDS}
PLOT_TITLES = {
    "bidirectional": "Bidirectional accuracy and repeatability",
    "directional": "Forward and backward runs",
    "runs": "Individual runs",
    "angles": "Pitch and yaw along the travel",
    "environment": "Environment during the test",
}

#: Size of every plot: the A4 text width (170 mm) at a resolution that keeps the PDF small.
WIDTH_IN, HEIGHT_IN, DPI = 6.7, 3.1, 130

UP_COLOR, DOWN_COLOR, MEAN_COLOR = "#1f5fa8", "#c0392b", "#222222"
GRID_COLOR, GRID_WIDTH = "#dddddd", 0.6
_RUN_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
               "#bcbd22", "#17becf")

#: mathtext for the plots of other modules (compare.py); this module's labels use _UARROW
_ARROW = {"up": r"\uparrow", "down": r"\downarrow"}
_UARROW = {"up": "↑", "down": "↓"}
_WORD = {"up": "forward", "down": "backward"}
_COLOR = {"up": UP_COLOR, "down": DOWN_COLOR}
#: x̄ (x + combining macron, U+0304), subscript i (U+1D62) and ij (+ U+2C7C): drawn by the font, no mathtext
XBAR_I, X_IJ = "x\u0304\u1d62", "x\u1d62\u2c7c"
DEVIATION_LABEL = f"deviation {X_IJ} (µm)"

#: Layouts kept per process (figure + Agg canvas, ~2 MB each): a worker's certificates share a few
_KEEP = 10
_PLACEHOLDER = np.array([0.0, 1.0])
#: air pressure as people read it (hPa), the one table of the CLI, certificate and viewer
_PRESSURE = ENVIRONMENT["pressure_pa"]


def _figure(height_in: float = HEIGHT_IN):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(WIDTH_IN, height_in), dpi=DPI)
    fig.patch.set_facecolor("white")
    return fig


def _style(ax, ylabel: str = DEVIATION_LABEL, xlabel: str = "target position (mm)", *,
           zero: bool = True) -> None:
    ax.set_xlabel(xlabel, fontsize=8)
    ax.set_ylabel(ylabel, fontsize=8)
    ax.tick_params(labelsize=7)
    ax.grid(True, color=GRID_COLOR, linewidth=GRID_WIDTH)
    if zero:
        ax.axhline(0.0, color="#999999", linewidth=0.7, zorder=1)
    ax.set_axisbelow(True)


def _tick_layer(ax, sides: Iterable[tuple[str, str]] = (("x", "bottom"), ("y", "left")), grid: bool = True):
    """:class:`_Ticks` for ``sides`` of ``ax``, drawn by one artist of the axes (below the data,
    as ``set_axisbelow``); returns its update (the tick positions for the current limits)."""
    from matplotlib.artist import Artist

    ticks = [_Ticks(ax, which, side, grid) for which, side in sides]

    class Layer(Artist):
        zorder = 0.5

        def draw(self, renderer):
            for t in ticks:
                for artist in t.artists:
                    artist.draw(renderer)

    layer = Layer()
    layer.set_in_layout(False)
    ax.add_artist(layer)  # no Line2D or Collection of the axes: left out of relim/autoscaling

    def update() -> None:
        for t in ticks:
            t.update()

    return update


def _set_band(band, x, lo, hi) -> None:
    """New bounds of a ``fill_between`` band (``FillBetweenPolyCollection.set_data``, matplotlib ≥ 3.10;
    before it one polygon along ``lo`` and back along ``hi``)."""
    if hasattr(band, "set_data"):
        band.set_data(x, lo, hi)
    else:  # pragma: no cover - matplotlib 3.8/3.9
        x, lo, hi = (np.asarray(v, dtype=np.float64) for v in (x, lo, hi))
        band.set_verts([np.column_stack([np.r_[x, x[::-1]], np.r_[lo, hi[::-1]]])])


def _rescale(*axes) -> None:
    """Data limits from the artists as they are now, then matplotlib's autoscaling (margins as
    for a new figure); an axis whose limits were set by hand keeps them."""
    for ax in axes:
        ax.relim()
    for ax in axes:
        ax.autoscale_view()


class _Ticks:
    """An axis' major tick marks and grid lines as two artists, placed where matplotlib's own
    locator puts them (``AutoLocator``, asked once per certificate, then fixed for the draw).

    matplotlib draws two Line2D per tick (mark, grid line) and asks the locator several times
    per draw: with the axes' other work that was two thirds of drawing a plot. The labels stay
    matplotlib's (its formatter, padding and label placement); only their positions are given."""

    def __init__(self, ax, which: str, side: str, grid: bool) -> None:
        import matplotlib
        from matplotlib import lines, markers
        from matplotlib.collections import LineCollection
        from matplotlib.ticker import AutoLocator

        self.axis = ax.xaxis if which == "x" else ax.yaxis
        self.which = which
        self.locator = AutoLocator()
        self.locator.set_axis(self.axis)
        rc = matplotlib.rcParams
        size, width, color = (rc[f"{which}tick.major.size"], rc[f"{which}tick.major.width"], rc[f"{which}tick.color"])
        marker = {"bottom": markers.TICKDOWN, "left": markers.TICKLEFT, "right": markers.TICKRIGHT}[side]
        trans = ax.get_xaxis_transform() if which == "x" else ax.get_yaxis_transform()
        self.at = {"bottom": 0.0, "left": 0.0, "right": 1.0}[side]
        self.marks = lines.Line2D([], [], linestyle="none", marker=marker, markersize=size, markeredgewidth=width,
                                  color=color, markeredgecolor=color, transform=trans, clip_on=False, zorder=0.5,
                                  label="_nolegend_")
        self.grid = None
        if grid:
            self.grid = LineCollection([], colors=GRID_COLOR, linewidths=GRID_WIDTH, transform=trans, zorder=0.5,
                                       label="_nolegend_", antialiaseds=True)
            self.grid.set_snap(True)
        ax.tick_params(axis=which, which="major", **{side: False})
        ax.grid(False, axis=which)
        self.artists = [a for a in (self.grid, self.marks) if a is not None]
        for artist in self.artists:
            artist.set_figure(ax.figure)

    def update(self) -> None:
        """Tick positions for the limits as they are now (call after the last limit change)."""
        self.axis.set_major_locator(self.locator)
        lo, hi = sorted(self.axis.get_view_interval())
        tol = (hi - lo) * 1e-10
        locs = [v for v in self.locator() if lo - tol <= v <= hi + tol]  # what Axis._update_ticks draws
        from matplotlib.ticker import FixedLocator

        self.axis.set_major_locator(FixedLocator(locs))
        if self.which == "x":
            self.marks.set_data(locs, [self.at] * len(locs))
            segments = [((v, 0.0), (v, 1.0)) for v in locs]
        else:
            self.marks.set_data([self.at] * len(locs), locs)
            segments = [((0.0, v), (1.0, v)) for v in locs]
        if self.grid is not None:
            self.grid.set_segments(segments)


def encode_png(rgb: np.ndarray, dpi: float = DPI) -> bytes:
    """An 8-bit RGB PNG (ISO/IEC 15948) of ``rgb`` (rows × columns × 3, uint8): IHDR, pHYs
    (the DPI, as PIL writes it), one IDAT (filter type 0 on every row, zlib level 1), IEND —
    no text, no time: the same pixels give the same bytes.

    Filter None because the plots are mostly flat colour that deflate's run matching already
    catches: on the seed's plots it is smaller than PIL's adaptive filtering at level 1 and
    ~2.5× faster. The certificate's PDF takes this IDAT stream as it is
    (:func:`.report.render.png_idat`), so what is written here is what the PDF holds."""
    h, w, _ = rgb.shape
    raw = np.zeros((h, 1 + 3 * w), dtype=np.uint8)
    raw[:, 1:] = rgb.reshape(h, 3 * w)
    ppm = int(dpi / 0.0254 + 0.5)

    def chunk(kind: bytes, body: bytes) -> bytes:
        return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))

    return b"".join((b"\x89PNG\r\n\x1a\n", chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0)),
                     chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
                     chunk(b"IDAT", zlib.compress(raw.tobytes(), 1)), chunk(b"IEND", b"")))


def _canvas_png(canvas) -> bytes:
    canvas.draw()
    return encode_png(np.asarray(canvas.buffer_rgba())[..., :3], canvas.figure.dpi)


def _write(path: str | os.PathLike[str], data: bytes) -> Path:
    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
    os.replace(tmp, path)
    return path


def save_png(fig, path: str | os.PathLike[str]) -> Path:
    """Write ``fig`` as an RGB PNG without Software/date metadata (byte-reproducible).

    RGB, not matplotlib's RGBA: the figures are opaque (white background), and WeasyPrint
    re-encodes an RGBA image as two streams (colour + soft mask) where an RGB one is one
    (:func:`encode_png`). The pixels are matplotlib's own Agg render."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    return _write(path, _canvas_png(FigureCanvasAgg(fig)))


def um(x) -> str:
    """The certificate's µm format (imported late: the report package imports this module)."""
    from .report.format import um as fmt

    return fmt(x)


# --- the kinds: each a layout key from the data, a build for that key, an update with the data ---

Update = Callable[[Any], None]


def _metrics_text(a: Analysis) -> str:
    """The figures beside the bidirectional plot, with their symbols from the one table."""
    m = a.iso.metrics
    if a.iso.bidirectional:
        keys = ("A", "E", "M", "R", "B", "B_mean")
    else:
        d = a.iso.directions[0]
        keys = (f"A_{d}", f"E_{d}", f"R_{d}")
    return "\n".join(f"{plain(ISO_METRICS[key].symbol)} = {um(m[key])} µm" for key in keys if key in m)


def _key_bidirectional(a: Analysis) -> Hashable:
    return tuple(a.iso.directions), bool(a.iso.bidirectional)


def _build_bidirectional(key) -> tuple[Any, Update]:
    """x̄↑/x̄↓/x̄ with x̄ ± 2s bands; the axis figures A, E, M, R, B, B̄ (the unidirectional
    A, E, R for a one-way test) in a box beside the plot."""
    dirs, bidirectional = key
    fig = _figure()
    ax = fig.add_axes((0.085, 0.14, 0.66, 0.80))
    x0 = _PLACEHOLDER
    fills, means = {}, {}
    for d in dirs:
        c, arrow = _COLOR[d], _UARROW[d]
        fills[d] = ax.fill_between(x0, x0, x0, color=c, alpha=0.16, linewidth=0,
                                   label=f"{XBAR_I}{arrow} ± 2s\u1d62{arrow}")
        means[d], = ax.plot(x0, x0, color=c, marker="^" if d == "up" else "v", markersize=4, linewidth=1.3,
                            label=f"{XBAR_I}{arrow} ({_WORD[d]})")
    mean = None
    if bidirectional:
        mean, = ax.plot(x0, x0, color=MEAN_COLOR, linestyle="--", linewidth=1.1, marker="o", markersize=2.5,
                        label=f"{XBAR_I} (mean)")
    _style(ax)
    ticks = _tick_layer(ax)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.02, 0.50), frameon=False, borderaxespad=0.0)
    fig.text(0.775, 0.94, "ISO 230-2", fontsize=8, fontweight="bold", va="top")
    figures = fig.text(0.775, 0.87, "", fontsize=7.5, va="top", linespacing=1.5)

    def update(a: Analysis) -> None:
        pos = a.iso.positions
        x = pos["target_mm"]
        for d in dirs:
            _set_band(fills[d], x, pos[f"mean_{d}_minus_2s_um"], pos[f"mean_{d}_plus_2s_um"])
            means[d].set_data(x, pos[f"mean_{d}_um"])
        if mean is not None:
            mean.set_data(x, pos["mean_um"])
        figures.set_text(_metrics_text(a))
        _rescale(ax)
        ticks()

    return fig, update


def _runs_of(a: Analysis, d: str) -> list[int]:
    p = a.points
    sel = p.up if d == "up" else ~p.up
    return [int(r) for r in np.unique(p.run[sel])]


def _run_curve(a: Analysis, run: int, d: str) -> tuple[np.ndarray, np.ndarray]:
    """One run's deviations in one direction, ordered by target."""
    p = a.points
    sel = (p.run == run) & (p.up if d == "up" else ~p.up)
    order = np.argsort(p.target_mm[sel])
    return p.target_mm[sel][order], p.deviation_um[sel][order]


def _key_directional(a: Analysis) -> Hashable:
    return tuple((d, len(_runs_of(a, d))) for d in a.iso.directions)


def _build_directional(key) -> tuple[Any, Update]:
    """One panel per direction (↑ forward, ↓ backward): every run's x_ij (thin), the mean x̄ᵢ
    and its x̄ᵢ ± 2sᵢ band, with E and R of that direction; both panels on one deviation scale."""
    fig = _figure()
    x0 = _PLACEHOLDER
    width = 0.84 / len(key) - (0.06 if len(key) == 2 else 0.0)
    panels = []
    for k, (d, n_runs) in enumerate(key):
        ax = fig.add_axes((0.085 + k * (width + 0.1), 0.14, width, 0.76))
        c = _COLOR[d]
        runs = [ax.plot(x0, x0, color=c, alpha=0.35, linewidth=0.8, marker=".", markersize=3)[0]
                for _ in range(n_runs)]
        band = ax.fill_between(x0, x0, x0, color=c, alpha=0.15, linewidth=0)
        mean, = ax.plot(x0, x0, color=c, linewidth=1.6)
        _style(ax, ylabel=DEVIATION_LABEL if k == 0 else "")
        panels.append((d, ax, runs, band, mean, _tick_layer(ax)))

    def update(a: Analysis) -> None:
        p = a.points
        pos = a.iso.positions
        x = pos["target_mm"]
        lo = float(np.min(p.deviation_um))
        hi = float(np.max(p.deviation_um))
        for d, *_ in panels:
            lo = min(lo, float(np.min(pos[f"mean_{d}_minus_2s_um"])))
            hi = max(hi, float(np.max(pos[f"mean_{d}_plus_2s_um"])))
        pad = 0.06 * (hi - lo or 1.0)
        for d, ax, runs, band, mean, ticks in panels:
            for line, run in zip(runs, _runs_of(a, d)):
                line.set_data(*_run_curve(a, run, d))
            _set_band(band, x, pos[f"mean_{d}_minus_2s_um"], pos[f"mean_{d}_plus_2s_um"])
            mean.set_data(x, pos[f"mean_{d}_um"])
            _rescale(ax)
            ax.set_ylim(lo - pad, hi + pad)
            ticks()
            e = a.iso.metrics.get(f"E_{d}")
            r = a.iso.metrics.get(f"R_{d}")
            arrow = _UARROW[d]
            ax.set_title(f"{_WORD[d].capitalize()} ({arrow}): E{arrow} = {um(e)} µm, R{arrow} = {um(r)} µm",
                         fontsize=7.5, y=1.0)  # y given: no search for ticks above the axes (there are none)

    return fig, update


def _key_runs(a: Analysis) -> Hashable:
    p = a.points
    runs = tuple(int(r) for r in np.unique(p.run))
    curves = tuple((run, d) for run in runs for d in a.iso.directions
                   if ((p.run == run) & (p.up if d == "up" else ~p.up)).any())
    return runs, tuple(a.iso.directions), curves


def _build_runs(key) -> tuple[Any, Update]:
    """Each run j and direction as a curve of x_ij: colour = run, solid = forward (↑), dashed = backward (↓)."""
    from matplotlib.lines import Line2D

    runs, dirs, curves = key
    fig = _figure()
    ax = fig.add_axes((0.085, 0.14, 0.74, 0.80))
    x0 = _PLACEHOLDER
    color = {run: _RUN_COLORS[i % len(_RUN_COLORS)] for i, run in enumerate(runs)}
    lines = [(run, d, ax.plot(x0, x0, color=color[run], linestyle="-" if d == "up" else "--", linewidth=1.0,
                              marker="^" if d == "up" else "v", markersize=3)[0]) for run, d in curves]
    _style(ax)
    ticks = _tick_layer(ax)
    handles = [Line2D([], [], color=color[r], linewidth=1.2, label=f"run {r}") for r in runs]
    for d in dirs:
        handles.append(Line2D([], [], color="#444444", linestyle="-" if d == "up" else "--", linewidth=1.0,
                              label=f"{_UARROW[d]} {_WORD[d]}"))
    ax.legend(handles=handles, fontsize=6.5, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False,
              borderaxespad=0.0)

    def update(a: Analysis) -> None:
        for run, d, line in lines:
            line.set_data(*_run_curve(a, run, d))
        _rescale(ax)
        ticks()

    return fig, update


_ANGLE_STYLES = {"pitch": ("#6a3d9a", "o"), "yaw": ("#b15928", "s")}


def _key_angles(a: Analysis) -> Hashable | None:
    ang = a.angles
    if ang is None:
        return None
    key = []
    for name in _ANGLE_STYLES:
        mean = ang.positions.get(f"{name}_urad")
        if mean is None or not np.isfinite(mean).any():
            continue
        sides = tuple(d for d in ("up", "down") if a.iso.bidirectional and ang.positions.get(f"{name}_{d}_urad") is not None)
        key.append((name, sides))
    return tuple(key) or None


def _build_angles(key) -> tuple[Any, Update]:
    """Per-target mean pitch and yaw (µrad, :mod:`.angles`), per direction (↑ ▲ / ↓ ▼) when
    both exist. No figure without angle data."""
    fig = _figure()
    ax = fig.add_axes((0.085, 0.14, 0.74, 0.80))
    x0 = _PLACEHOLDER
    lines = []
    for name, sides in key:
        color, marker = _ANGLE_STYLES[name]
        lines.append((f"{name}_urad", ax.plot(x0, x0, color=color, marker=marker, markersize=3.5, linewidth=1.4,
                                               label=f"{name} (mean)")[0]))
        for d in sides:
            lines.append((f"{name}_{d}_urad", ax.plot(
                x0, x0, color=color, linestyle="none", marker="^" if d == "up" else "v", markersize=4.5,
                markerfacecolor="none", markeredgewidth=0.8, label=f"{name} {_UARROW[d]}")[0]))
    _style(ax, ylabel="angle (µrad)")
    ticks = _tick_layer(ax)
    ax.legend(fontsize=6.5, loc="upper left", bbox_to_anchor=(1.02, 1.0), frameon=False, borderaxespad=0.0)

    def update(a: Analysis) -> None:
        ang = a.angles
        for col, line in lines:
            line.set_data(ang.targets_mm, ang.positions[col])
        _rescale(ax)
        ticks()

    return fig, update


_ENV_TEMPS = (("air_temp_c", "air temperature", "#1f77b4"), ("material_temp_c", "material temperature", "#2ca02c"))


def _env_series(env: Mapping[str, np.ndarray] | None, t0: float | None):
    """(minutes since the start, time order, the columns with a finite value) of the env table, or None."""
    if env is None or "time" not in env or len(env["time"]) == 0:
        return None
    t = np.asarray(env["time"], dtype=np.float64)
    order = np.argsort(t, kind="stable")
    t = t[order]
    start = float(t0) if t0 is not None else float(t[0])
    cols = {}
    for col in (*(c for c, _, _ in _ENV_TEMPS), "pressure_pa"):
        v = env.get(col)
        if v is not None:
            v = np.asarray(v, dtype=np.float64)[order]
            if np.isfinite(v).any():
                cols[col] = v
    return (t - start) / 60.0, cols


def _key_environment(series) -> Hashable | None:
    if series is None or not series[1]:
        return None
    return tuple(series[1])


def _build_environment(key) -> tuple[Any, Update]:
    """Temperatures (°C, left axis) and air pressure (hPa, right axis: the contract's Pa read as
    :data:`axiscal.schemas.metrics.ENVIRONMENT` says, as on the certificate) over the test time (min).

    ``env`` columns: ``time`` (s), ``air_temp_c``, optional ``material_temp_c``,
    ``pressure_pa`` (NaN where a sensor had no value)."""
    fig = _figure()
    ax = fig.add_axes((0.105, 0.14, 0.72, 0.72))
    x0 = _PLACEHOLDER
    lines = []
    for col, label, color in _ENV_TEMPS:
        if col in key:
            lines.append((col, ax.plot(x0, x0, color=color, linewidth=1.2, marker=".", markersize=2.5, label=label)[0]))
    _style(ax, ylabel="temperature (°C)", xlabel="time since the start of the test (min)", zero=False)
    ax.ticklabel_format(axis="y", useOffset=False)
    axes = [ax]
    tick_updates = [_tick_layer(ax)]
    if "pressure_pa" in key:
        ax2 = ax.twinx()
        lines.append(("pressure_pa", ax2.plot(x0, x0, color="#7f7f7f", linewidth=1.0, linestyle="--",
                                               label="air pressure")[0]))
        ax2.set_ylabel(f"air pressure ({_PRESSURE.unit})", fontsize=8)
        ax2.tick_params(labelsize=7)
        ax2.ticklabel_format(axis="y", useOffset=False, style="plain")
        axes.append(ax2)
        tick_updates.append(_tick_layer(ax2, (("y", "right"),), grid=False))
    ax.legend(handles=[line for _, line in lines], fontsize=6.5, loc="lower left", bbox_to_anchor=(0.0, 1.01),
              ncol=len(lines), frameon=False, borderaxespad=0.0)

    def update(series) -> None:
        minutes, cols = series
        for col, line in lines:
            line.set_data(minutes, cols[col] * _PRESSURE.scale if col == "pressure_pa" else cols[col])
        _rescale(*axes)
        for ticks in tick_updates:
            ticks()

    return fig, update


#: kind → (the data its update takes, from the analysis and the env table; its layout key; its build)
_KINDS: dict[str, tuple[Callable[..., Any], Callable[[Any], Hashable | None], Callable[[Any], tuple[Any, Update]]]] = {
    "bidirectional": (lambda a, env, t0: a, _key_bidirectional, _build_bidirectional),
    "directional": (lambda a, env, t0: a, _key_directional, _build_directional),
    "runs": (lambda a, env, t0: a, _key_runs, _build_runs),
    "angles": (lambda a, env, t0: a, _key_angles, _build_angles),
    "environment": (lambda a, env, t0: _env_series(env, t0), _key_environment, _build_environment),
}


class _Layout:
    """One kind's figure for one layout key, with its canvas (whose renderer keeps matplotlib's
    text-metrics cache) and the update that puts a certificate's data into it.

    The legends depend on the layout only, and sit outside the axes where nothing else draws:
    they are drawn once, their pixels kept (``copy_from_bbox``) and put back after each draw
    (``restore_region``) instead of being laid out again — a fifth of a plot's drawing (the
    blitting of matplotlib's guide "Faster rendering by using blitting", the other way round:
    https://matplotlib.org/stable/users/explain/animations/blitting.html).
    ``static=False`` draws them every time (the test that the two are the same pixels)."""

    __slots__ = ("canvas", "update", "regions", "static")

    def __init__(self, kind: str, key: Hashable, *, static: bool = True) -> None:
        from .plottext import Canvas

        fig, self.update = _KINDS[kind][2](key)
        self.canvas = Canvas(fig)
        self.regions: list[Any] | None = None
        self.static = static

    def _keep_legends(self) -> None:
        from matplotlib.transforms import Bbox

        fig = self.canvas.figure
        legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(fig.legends)
        self.canvas.draw()
        renderer = self.canvas.get_renderer()
        self.regions = []
        for legend in legends:
            (x0, y0), (x1, y1) = legend.get_window_extent(renderer).get_points()
            box = Bbox.from_extents(np.floor(x0) - 2, np.floor(y0) - 2, np.ceil(x1) + 2, np.ceil(y1) + 2)
            self.regions.append(self.canvas.copy_from_bbox(box))
            legend.set_visible(False)

    def png(self, data: Any) -> bytes:
        self.update(data)
        if not self.static:
            return _canvas_png(self.canvas)
        if self.regions is None:
            self._keep_legends()  # the first certificate of the layout: drawn with its legends once
        self.canvas.draw()
        for region in self.regions:
            self.canvas.restore_region(region)
        return encode_png(np.asarray(self.canvas.buffer_rgba())[..., :3], self.canvas.figure.dpi)


_lock = threading.Lock()  # one figure draws at a time (matplotlib's Figure.draw holds a lock anyway)
_layouts: OrderedDict[tuple[str, Hashable], _Layout] = OrderedDict()


def plots_with_data(a: Analysis, kinds: Iterable[str] = PLOT_KINDS, *, env: Mapping[str, np.ndarray] | None = None,
                    t0: float | None = None) -> list[str]:
    """The kinds :func:`render_plots` draws for these data, in order, without drawing them (the
    certificate can name its figures while they are drawn elsewhere). Unknown kinds: ValueError."""
    made = []
    for kind in kinds:
        if kind not in _KINDS:
            raise ValueError(f"unknown plot {kind!r} (choose from {', '.join(PLOT_KINDS)})")
        take, key_of, _ = _KINDS[kind]
        if key_of(take(a, env, t0)) is not None:
            made.append(kind)
    return made


def plot_png(kind: str, a: Analysis, *, env: Mapping[str, np.ndarray] | None = None, t0: float | None = None,
             reuse: bool = True, static: bool = True) -> bytes | None:
    """One kind's PNG bytes, or None when the data have nothing to show for it (no angles, no
    environment readings). ``reuse=False``: a figure of its own, not kept (the same bytes);
    ``static=False``: its legends drawn as any artist, not put back from the first draw (the same bytes)."""
    if kind not in _KINDS:
        raise ValueError(f"unknown plot {kind!r} (choose from {', '.join(PLOT_KINDS)})")
    take, key_of, _ = _KINDS[kind]
    data = take(a, env, t0)
    key = key_of(data)
    if key is None:
        return None
    if not reuse:
        return _Layout(kind, key, static=static).png(data)
    with _lock:
        layout = _layouts.pop((kind, key), None) or _Layout(kind, key)
        _layouts[(kind, key)] = layout  # most recently used last
        while len(_layouts) > _KEEP:
            _layouts.popitem(last=False)
        return layout.png(data)


def warm_up() -> None:
    """Import matplotlib and draw a small figure with the plots' characters once (fonts,
    caches), so the first certificate does not pay for it (the worker and its plot processes call this)."""
    fig = _figure(1.0)
    ax = fig.add_subplot()
    ax.plot([0, 1], [0, 1])
    ax.set_xlabel(f"{XBAR_I}↑ {X_IJ} ↓ µm µrad °C")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    _canvas_png(FigureCanvasAgg(fig))


def render_plots(a: Analysis, out_dir: str | os.PathLike[str], kinds: Iterable[str] = PLOT_KINDS, *,
                 env: Mapping[str, np.ndarray] | None = None, t0: float | None = None) -> dict[str, Path]:
    """Draw the requested kinds into ``out_dir``; returns kind → path of the plots drawn
    (a kind without data — no angles, no environment readings — is skipped)."""
    out = Path(out_dir)
    made: dict[str, Path] = {}
    for kind in kinds:
        png = plot_png(kind, a, env=env, t0=t0)
        if png is not None:
            made[kind] = _write(out / PLOT_FILES[kind], png)
    return made
