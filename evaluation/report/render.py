"""HTML from the jinja2 template, PDF from the HTML with WeasyPrint.

The HTML is self-contained but for the plot images, which it names relative to the run
directory (``plot-*.png``), so ``report.html`` opens in a browser straight from there;
WeasyPrint gets the same names served from memory under a fixed base URL (``_fetcher``),
so the PDF does not depend on where the run directory is.
"""

from __future__ import annotations

import base64
import gc
import io
import os
import re
import struct
import threading
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from collections.abc import Callable
from typing import Any

TEMPLATES = Path(__file__).with_name("templates")
TEMPLATE = "certificate.html.j2"
CSS = "certificate.css"


def _cssstr(value: Any) -> str:
    """Text safe inside a CSS double-quoted string (page header/footer content)."""
    return str(value).replace("\\", "\\\\").replace('"', '\\"').replace("\n", " ").replace("<", "\\3c ")


@lru_cache(maxsize=1)
def _environment():
    import jinja2

    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(TEMPLATES)),
        autoescape=jinja2.select_autoescape(["html", "j2"]),
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
        undefined=jinja2.StrictUndefined,
    )
    env.filters["cssstr"] = _cssstr
    return env


def render_html(context: dict[str, Any]) -> str:
    from markupsafe import Markup

    css = (TEMPLATES / CSS).read_text(encoding="utf-8")
    return _environment().get_template(TEMPLATE).render(css=Markup(css), **context)


_IMG = re.compile(r'src="([A-Za-z0-9_.\-]+\.png)"')

#: The base URL the certificate's relative image names resolve against: a name under the
#: reserved ``.invalid`` domain (RFC 6761 §6.4), never fetched — :class:`_RunFiles` answers it
#: from memory. A fixed base keeps the PDF bytes independent of where the run directory is
#: (WeasyPrint names an embedded image after a hash of its URL).
BASE_URL = "https://certificate.axiscal.invalid/"


def inline_images(html: str, base_dir: str | os.PathLike[str], images: Callable[[str], bytes] | None = None) -> str:
    """The plots as ``data:`` URIs (the fallback for a WeasyPrint without the ``URLFetcher``
    class API, before v68): the same location-independent PDF, but WeasyPrint then parses
    and hashes every image's base64 text."""
    base = Path(base_dir)

    def sub(m: re.Match) -> str:
        data = base64.b64encode(images(m.group(1)) if images else (base / m.group(1)).read_bytes()).decode("ascii")
        return f'src="data:image/png;base64,{data}"'

    return _IMG.sub(sub, html)


def _fetcher(html: str, base_dir: str | os.PathLike[str], images: Callable[[str], bytes] | None = None):
    """A WeasyPrint URL fetcher that serves the document's own images (``src="plot-*.png"``,
    read from ``base_dir``) from memory and refuses every other URL: a certificate never
    reads the network or another file. A ``URLFetcher`` subclass with its own ``fetch``
    returning a ``URLFetcherResponse``: the extension point ``weasyprint.urls.URLFetcher``
    documents (class API since WeasyPrint 68, Kozea/WeasyPrint#2609; the only one in 70)."""
    from weasyprint.urls import URLFetcher, URLFetcherResponse

    base = Path(base_dir)
    read = images or (lambda name: (base / name).read_bytes())
    names = {BASE_URL + name: name for name in _IMG.findall(html)}

    class _RunFiles(URLFetcher):
        def fetch(self, url, headers=None):
            if url not in names:
                raise ValueError(f"not one of the certificate's own images: {url}")
            return URLFetcherResponse(url, read(names[url]), {"Content-Type": "image/png"})

    return _RunFiles()


#: One WeasyPrint font configuration for every document of the process, behind one lock.
#: WeasyPrint makes a new ``FontConfiguration`` per document when it is given none; its
#: native fontconfig/Pango memory is never returned (+0.26 MB per certificate in the
#: worker, issue 16) and building it is ~15 % of a certificate's render time. Shared, the
#: PDF bytes are the same (``font_config=`` of ``HTML.write_pdf``, WeasyPrint API
#: reference, "Fonts"); the lock because Pango/fontconfig state is not documented as
#: thread-safe and workers built in one process (tests, ``axiscal report``) may render at once.
_PDF_LOCK = threading.Lock()


@lru_cache(maxsize=1)
def font_config():
    """The process's one :class:`weasyprint.text.fonts.FontConfiguration` (and WeasyPrint's
    font names freed: :func:`.weasyleaks.free_font_names`)."""
    from weasyprint.text.fonts import FontConfiguration

    from .weasyleaks import free_font_names

    free_font_names()
    return FontConfiguration()


_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


def png_idat(data: bytes) -> bytes | None:
    """The zlib stream of a PNG's IDAT chunks, when a PDF can take it as it is: 8-bit greyscale
    or RGB (colour type 0 or 2), not interlaced. PNG's filtered, deflated rows are exactly what
    a PDF image stream with ``/FlateDecode`` and ``/DecodeParms << /Predictor 15 >>`` holds
    (PDF 32000-1:2008 §7.4.4.4, PNG spec §4, §11.2.2); None for any other PNG."""
    if data[:8] != _PNG_SIGNATURE or data[12:16] != b"IHDR" or data[24] != 8 or data[25] not in (0, 2) or data[28] != 0:
        return None
    out, i = [], 8
    while i + 8 <= len(data):
        n, kind = struct.unpack(">I4s", data[i:i + 8])
        if kind == b"IDAT":
            out.append(data[i + 8:i + 8 + n])
        i += 12 + n
    return b"".join(out)


@lru_cache(maxsize=1)
def _embed_png_as_is() -> bool:
    """Let WeasyPrint embed the plots' PNG data as it is instead of decoding and re-deflating it.

    WeasyPrint (70; ``images.RasterImage.get_x_object``) opens every PNG with Pillow, saves
    it again as PNG and keeps that file's IDAT data for the PDF stream: a full decode and a
    zlib level-6 encode of each plot, ~10 % of the certificate's render (issue 16). Its
    ``_get_png_data`` is given the image opened from the PNG's own bytes; for a PNG the PDF can
    take as it is (:func:`png_idat`) this returns those bytes' IDAT data — the same pixels
    (tests/evaluation/test_render_speed_invariants.py compares them), a few % larger PDF
    (the plots are deflated at level 1). Any other image (alpha, palette, 16 bit, resized)
    goes WeasyPrint's own way. False, and nothing patched, on a WeasyPrint without that method."""
    from weasyprint import images

    own = images.RasterImage.__dict__.get("_get_png_data")
    if not isinstance(own, staticmethod):
        return False
    if getattr(own.__func__, "axiscal_as_is", False):  # already in place
        return True

    def get_png_data(pillow_image):
        fp = getattr(pillow_image, "fp", None)
        if pillow_image.format == "PNG" and isinstance(fp, io.BytesIO):
            idat = png_idat(fp.getvalue())
            if idat is not None:
                return idat
        return own.__func__(pillow_image)

    get_png_data.axiscal_as_is = True
    images.RasterImage._get_png_data = staticmethod(get_png_data)
    return True


@contextmanager
def gc_paused():
    """The cyclic garbage collector off for the duration (restored after, as it was).

    A render allocates ~10⁵ container objects (boxes, style dicts); each allocation burst
    triggers collections, and in a worker that holds polars/numpy/matplotlib every full
    collection walks their objects too: 10–20 % of the render's CPU (issue 16; the time
    cProfile charged to trivial cssselect2/StyleFor functions). The render's garbage is
    collected by the next automatic collection after it; reference counting frees most of
    it at once. ``gc.disable``/``gc.isenabled`` (Python docs, "gc")."""
    was = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was:
            gc.enable()


def write_pdf(html: str, base_dir: str | os.PathLike[str], path: str | os.PathLike[str], *,
              images: Callable[[str], bytes] | None = None) -> Path:
    """Render ``html`` (images relative to ``base_dir``) to ``path`` (temp file + rename:
    a reader never sees half a PDF). ``images``: name → PNG bytes, called when WeasyPrint
    builds the image's box (after the style cascade), so plots still being drawn elsewhere
    (:class:`axiscal.artefacts.plotpool.PendingPlots`) are waited for only then."""
    import weasyprint

    path = Path(path)
    tmp = path.with_name(path.name + ".tmp")
    if hasattr(weasyprint.urls, "URLFetcherResponse"):
        source = {"string": html, "base_url": BASE_URL, "url_fetcher": _fetcher(html, base_dir, images)}
    else:  # pragma: no cover - WeasyPrint < 68
        source = {"string": inline_images(html, base_dir, images), "base_url": "about:blank"}
    with _PDF_LOCK, gc_paused():
        _embed_png_as_is()
        weasyprint.HTML(**source).write_pdf(str(tmp), font_config=font_config())
    os.replace(tmp, path)
    return path


def warm_up() -> None:
    """Import WeasyPrint and matplotlib and load the fonts once, so the first certificate
    after a run is not the one that pays ~1.5 s of imports (the worker calls this at start)."""
    import weasyprint

    from ..plots import warm_up as warm_up_plots

    with _PDF_LOCK:
        weasyprint.HTML(string="<p style='font-family: DejaVu Sans'>µ ↑ ↓ ° Δ x̄</p>").write_pdf(
            io.BytesIO(), font_config=font_config())
    warm_up_plots()
