"""Text for the plots' Agg canvas drawn from glyph bitmaps kept per process (issue 16 goal 3).

matplotlib ≥ 3.11 lays out (libraqm) and rasterises (FreeType) every glyph of every text on
every draw, at 1/64-pixel positions (``RendererAgg._draw_text_glyphs_and_boxes``); that was
half of drawing a certificate's plot. Here a text's origin is rounded to a whole pixel —
what matplotlib's Agg did up to 3.10 (``draw_text`` rounded the bitmap's position) — so
its glyph bitmaps and their offsets from the origin depend only on the string, the font
properties, the angle and antialiasing: they are recorded the first time (the renderer's
own calls to ``draw_text_image``) and replayed afterwards. Tick labels, legends and axis
labels repeat from certificate to certificate; a replay draws the same pixels as the
first time, so a plot's bytes do not depend on what was drawn before.

A matplotlib without that private method (3.8–3.10, which already draw a text as one
bitmap at a whole pixel) is left alone: :class:`TextCachingRenderer` is then RendererAgg.
"""

from __future__ import annotations

import threading
from collections import OrderedDict
from typing import Any

from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg

#: texts kept (a few glyph bitmaps of ~100 bytes each): a worker's plots use a few hundred
KEEP = 4000
_CAN = hasattr(RendererAgg, "_draw_text_glyphs_and_boxes")
_texts: OrderedDict[tuple, tuple[tuple[Any, int, int], ...]] = OrderedDict()
_lock = threading.Lock()


_heights: dict[tuple, tuple[float | None, float | None, float | None]] = {}


def _font_heights(prop, dpi: float) -> tuple[float | None, float | None, float | None]:
    """What ``Text._get_layout`` (matplotlib 3.11) computes without the hook, line for line."""
    from matplotlib.font_manager import fontManager, get_font

    font = get_font(fontManager._find_fonts_by_props(prop))
    for table_name, linegap_key, ascent_key, descent_key in (
            ("OS/2", "sTypoLineGap", "sTypoAscender", "sTypoDescender"), ("hhea", "lineGap", "ascent", "descent")):
        table = font.get_sfnt_table(table_name)
        if table is None:
            continue
        scale = 1 / font.get_sfnt_table("head")["unitsPerEm"] * prop.get_size_in_points() * dpi / 72
        return table[ascent_key] * scale, -table[descent_key] * scale, table[linegap_key] * scale
    return None, None, None


class _Recorder:
    """Stands in for the C++ renderer while a text is drawn: forwards and records each glyph."""

    __slots__ = ("real", "glyphs", "x", "y")

    def __init__(self, real, x: int, y: int) -> None:
        self.real, self.glyphs, self.x, self.y = real, [], x, y

    def draw_text_image(self, image, left, bottom, angle, gc) -> None:
        self.glyphs.append((image.copy(), int(left) - self.x, int(bottom) - self.y))
        self.real.draw_text_image(image, left, bottom, angle, gc)

    def __getattr__(self, name):
        return getattr(self.real, name)


class TextCachingRenderer(RendererAgg):
    def _get_font_height_metrics(self, prop):
        """(ascent, descent, line gap) in pixels of ``prop``'s font, kept per font and size: the
        hook matplotlib's ``Text._get_layout`` asks a renderer first (its PDF backend's); the
        numbers are the ones it reads from the font's OS/2 or hhea table itself otherwise."""
        key = (prop, self.dpi)
        with _lock:
            found = _heights.get(key)
        if found is None:
            found = _font_heights(prop, self.dpi)
            with _lock:
                _heights[(prop.copy(), self.dpi)] = found
        return found

    def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
        if (not _CAN or ismath or (mtext is not None and (mtext.get_fontfeatures() or mtext.get_language()))):
            return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
        x, y = round(x), round(y)
        key = (s, prop, float(angle), bool(gc.get_antialiased()), self.dpi)
        with _lock:
            glyphs = _texts.get(key)
            if glyphs is not None:
                _texts.move_to_end(key)
        if glyphs is None:
            real = self._renderer
            rec = self._renderer = _Recorder(real, x, y)
            try:
                super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
            finally:
                self._renderer = real
            with _lock:
                _texts[(s, prop.copy(), *key[2:])] = tuple(rec.glyphs)
                while len(_texts) > KEEP:
                    _texts.popitem(last=False)
            return None
        draw = self._renderer.draw_text_image
        for image, dx, dy in glyphs:
            draw(image, x + dx, y + dy, 0, gc)
        return None


class Canvas(FigureCanvasAgg):
    """FigureCanvasAgg drawing with :class:`TextCachingRenderer`."""

    def get_renderer(self):
        w, h = self.get_width_height(physical=True)
        key = w, h, self.figure.dpi
        if self._lastKey != key:
            self.renderer = TextCachingRenderer(w, h, self.figure.dpi)
            self._lastKey = key
        return self.renderer


__all__ = ["Canvas", "KEEP", "TextCachingRenderer"]
