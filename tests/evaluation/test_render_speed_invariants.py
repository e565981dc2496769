"""What keeps the certificate's WeasyPrint stage fast (issue 16 goal 3), as invariants that can fail.

Speed itself is measured in ``benchmarks/bench_certificate.py`` ("PDF (WeasyPrint)"), never
here; these pin the levers (``evaluation/report/render.py``, ``templates/certificate.css``):
images served from memory, no garbage collection inside a render, no flex layout.
"""

from __future__ import annotations

import gc
import shutil
import sys
from pathlib import Path

import pytest

from axiscal.artefacts import build_artefacts
from axiscal.evaluation.report.render import write_pdf

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "points-10x5.parquet"


def _png(path: Path, rgb: tuple[int, int, int]) -> Path:
    from PIL import Image

    Image.new("RGB", (40, 20), rgb).save(path, format="PNG")
    return path


def _images(pdf: Path) -> int:
    from pypdf import PdfReader

    return sum(len(p.images) for p in PdfReader(str(pdf)).pages)


@pytest.fixture(scope="module")
def certificate_html(tmp_path_factory) -> str:
    """The real certificate's HTML (the example 10 × 5 points, no plots: the layout is what is measured)."""
    d = tmp_path_factory.mktemp("cert")
    shutil.copy(EXAMPLE, d / "points.parquet")
    r = build_artefacts(d, plots=[])
    assert r.error is None
    return (d / "report.html").read_text(encoding="utf-8")


def test_the_certificate_embeds_only_its_own_images_and_fetches_nothing_else(tmp_path):
    """Its plots come from memory (no base64 to parse); any other URL is refused, not read from disk or the net."""
    _png(tmp_path / "plot-a.png", (200, 30, 30))
    elsewhere = _png(tmp_path.parent / f"{tmp_path.name}-other.png", (30, 30, 200))
    html = (f'<html><body><img src="plot-a.png"><img src="{elsewhere.as_uri()}">'
            '<img src="https://example.invalid/x.png"></body></html>')
    write_pdf(html, tmp_path, tmp_path / "r.pdf")
    assert _images(tmp_path / "r.pdf") == 1


def test_the_pdf_does_not_depend_on_where_the_run_directory_is(tmp_path):
    html = '<html><body><p>E = 3.2 µm</p><img src="plot-a.png"></body></html>'
    for name in ("one", "two"):
        (tmp_path / name).mkdir()
        _png(tmp_path / name / "plot-a.png", (10, 120, 10))
        write_pdf(html, tmp_path / name, tmp_path / name / "r.pdf")
    assert (tmp_path / "one" / "r.pdf").read_bytes() == (tmp_path / "two" / "r.pdf").read_bytes()
    assert _images(tmp_path / "one" / "r.pdf") == 1


def test_no_garbage_collection_runs_inside_a_render_and_the_collector_is_restored(certificate_html, tmp_path):
    runs: list[int] = []  # collections that started while WeasyPrint's code was on the stack

    def count(phase, info):
        f = sys._getframe(1)
        while phase == "start" and f is not None:
            if "weasyprint" in f.f_code.co_filename:
                runs.append(info["generation"])
                break
            f = f.f_back

    gc.callbacks.append(count)
    try:
        write_pdf(certificate_html, tmp_path, tmp_path / "r.pdf")
    finally:
        gc.callbacks.remove(count)
    assert runs == [] and gc.isenabled()
    gc.disable()
    try:  # a caller that has it off keeps it off
        write_pdf("<p>x</p>", tmp_path, tmp_path / "s.pdf")
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_the_certificate_has_no_flex_layout(certificate_html):
    """Flex items are measured and laid out several times by WeasyPrint; the two figure columns are a table row."""
    import weasyprint
    from weasyprint.formatting_structure.boxes import FlexContainerBox

    doc = weasyprint.HTML(string=certificate_html, base_url="about:blank").render()

    def walk(box):
        yield box
        for child in getattr(box, "children", ()):
            yield from walk(child)

    boxes = [b for page in doc.pages for b in walk(page._page_box)]
    assert len(doc.pages) >= 3 and any("ISO 230-2:2014" in getattr(b, "text", "") for b in boxes)
    assert not [b for b in boxes if isinstance(b, FlexContainerBox)]


def _xobjects(pdf: Path) -> list:
    from pypdf import PdfReader

    out = []
    for page in PdfReader(str(pdf)).pages:
        xo = page["/Resources"].get("/XObject") or {}
        out += [xo[name].get_object() for name in xo]
    return out


def test_a_plot_png_is_embedded_as_it_is_with_the_same_pixels(tmp_path):
    """No decode and re-deflate of each plot: the PDF image stream is the PNG's own IDAT data."""
    import numpy as np
    from PIL import Image

    from axiscal.evaluation.report.render import png_idat

    rng = np.random.default_rng(3)
    pixels = rng.integers(0, 256, (37, 53, 3), dtype=np.uint8)
    pixels[:, :20] = 255  # rows that the PNG filters differently from noise
    Image.fromarray(pixels).save(tmp_path / "plot-a.png", format="PNG", compress_level=1)
    Image.fromarray(pixels).convert("RGBA").save(tmp_path / "plot-b.png", format="PNG")  # alpha: WeasyPrint's own way
    write_pdf('<html><body><img src="plot-a.png"><img src="plot-b.png"></body></html>', tmp_path, tmp_path / "r.pdf")
    (image,) = [x for x in _xobjects(tmp_path / "r.pdf") if "/SMask" not in x]
    assert image._data == png_idat((tmp_path / "plot-a.png").read_bytes())
    from pypdf import PdfReader

    got = [np.asarray(i.image.convert("RGB")) for i in PdfReader(str(tmp_path / "r.pdf")).pages[0].images]
    assert len(got) == 2 and all((g == pixels).all() for g in got)


def test_only_plain_8_bit_rgb_or_grey_pngs_are_taken_as_they_are(tmp_path):
    from PIL import Image

    from axiscal.evaluation.report.render import png_idat

    def png(mode, **kw):
        f = tmp_path / f"{mode}.png"
        Image.new(mode, (4, 3)).save(f, format="PNG", **kw)
        return f.read_bytes()

    assert png_idat(png("RGB")) and png_idat(png("L"))
    assert png_idat(png("RGBA")) is None and png_idat(png("P")) is None and png_idat(png("I;16")) is None
    interlaced = bytearray(png("RGB"))
    interlaced[28] = 1  # IHDR interlace method: Adam7
    assert png_idat(bytes(interlaced)) is None and png_idat(b"not a png") is None


def test_images_are_asked_for_when_laid_out_not_read_from_disk(tmp_path):
    """The plots may still be drawing elsewhere (artefacts/plotpool.PendingPlots.png): write_pdf
    asks its ``images`` callable once per image name and never reads the directory."""
    src = _png(tmp_path / "drawn-elsewhere.png", (200, 30, 30)).read_bytes()
    asked: list[str] = []

    def images(name: str) -> bytes:
        asked.append(name)
        return src

    html = '<html><body><p>E = 3.2 µm</p><img src="plot-a.png"><img src="plot-b.png"></body></html>'
    write_pdf(html, tmp_path / "no-such-dir", tmp_path / "r.pdf", images=images)
    assert sorted(asked) == ["plot-a.png", "plot-b.png"]
    assert _images(tmp_path / "r.pdf") == 2
