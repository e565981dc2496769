"""A work-around for a native leak of WeasyPrint per document (issue 16 goal 4: the worker's
memory flat over hundreds of certificates).

WeasyPrint 70's ``pdf/fonts.py`` (``Font.__init__``, once per font per document) names each
font with ``ffi.string(pango.pango_font_description_to_string(description))`` and never frees
the string, which Pango documents as "a new string that must be freed with g_free()"
(docs.gtk.org/Pango/method.FontDescription.to_string.html): 128 B per font, 3–4 fonts per
certificate. Small, but every such chunk left in the heap after a build pins a page the
build's freed memory would otherwise give back (``malloc_trim``): the worker's RSS grew
~9 pages per certificate from ~45 leaked chunks (benchmarks/NOTES.md, 2026-12-15 h16rss).

Fixed here, not patched in WeasyPrint: that module alone sees Pango through a proxy whose
``pango_font_description_to_string`` hands the string over to ``ffi.gc`` with ``g_free`` as
its destructor; ``ffi.string`` copies it first, so the bytes WeasyPrint uses are the same.
Installed only when the module's source makes exactly that call and frees nothing with
``g_free`` itself (a WeasyPrint that fixes it is left alone — no double free), and when
GLib's ``g_free`` can be loaded; reported upstream-worthy in benchmarks/NOTES.md.
"""

from __future__ import annotations

import ctypes
import ctypes.util
import inspect
import re

#: the leaking call as WeasyPrint 70 writes it
_LEAK = re.compile(r"ffi\.string\(\s*pango\.pango_font_description_to_string\(")


class _PangoFreeingFontNames:
    """WeasyPrint's Pango library object, but for the one call whose result is now freed."""

    axiscal_frees_font_names = True

    def __init__(self, lib, ffi, g_free):
        self._lib, self._ffi = lib, ffi
        self._free = lambda p: g_free(int(ffi.cast("uintptr_t", p)))

    def __getattr__(self, name):
        value = getattr(self._lib, name)
        setattr(self, name, value)  # looked up once: later calls go straight to the library
        return value

    def pango_font_description_to_string(self, desc):
        return self._ffi.gc(self._lib.pango_font_description_to_string(desc), self._free)


def _g_free():
    """GLib's ``g_free`` (ctypes), None where GLib cannot be loaded by name."""
    name = ctypes.util.find_library("glib-2.0") or "libglib-2.0.so.0"
    try:
        fn = ctypes.CDLL(name).g_free
    except (OSError, AttributeError):
        return None
    fn.argtypes, fn.restype = [ctypes.c_void_p], None
    return fn


def free_font_names() -> bool:
    """Make WeasyPrint's ``pdf/fonts.py`` free the font-name strings it asks Pango for; True
    when in place (idempotent), False — nothing changed — on a WeasyPrint that does not leak
    them the same way or without GLib's ``g_free``."""
    from weasyprint.pdf import fonts

    pango = getattr(fonts, "pango", None)
    if pango is None:
        return False
    if getattr(pango, "axiscal_frees_font_names", False):
        return True
    try:
        source = inspect.getsource(fonts)
    except (OSError, TypeError):
        return False
    if len(_LEAK.findall(source)) != 1 or source.count("pango_font_description_to_string") != 1 or "g_free" in source:
        return False
    g_free = _g_free()
    if g_free is None:
        return False
    fonts.pango = _PangoFreeingFontNames(pango, fonts.ffi, g_free)
    return True
