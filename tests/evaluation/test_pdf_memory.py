"""The certificate renderer's memory per document (issue 16 goal 4): flat, not +0.26 MB each.

WeasyPrint makes a new ``FontConfiguration`` per document when given none, and its native
(fontconfig/Pango) memory is never returned; the renderer shares one per process
(:func:`axiscal.evaluation.report.render.font_config`). The whole worker path over many
certificates is measured by ``benchmarks/bench_certificate.py`` (RSS slope per artefact set).
"""

from __future__ import annotations

import gc

import psutil

from axiscal.evaluation.report.render import font_config, write_pdf

#: a page with what the certificate uses: DejaVu Sans and Mono, µ ↑ ↓ ° Δ x̄, a table
PAGE = ("<html><body style='font-family: DejaVu Sans'><h1>µ ↑ ↓ ° Δ x̄</h1><table><tr><td>E</td>"
        "<td>1.234 µm</td></tr></table><code style='font-family: DejaVu Sans Mono'>sha256</code></body></html>")


def _rss_mb() -> float:
    gc.collect()
    return psutil.Process().memory_info().rss / 2**20


def test_documents_share_one_font_configuration_and_memory_stays_flat(tmp_path):
    assert font_config() is font_config()
    for _ in range(5):  # warm: the font configuration and its caches exist
        write_pdf(PAGE, tmp_path, tmp_path / "warm.pdf")
    before = _rss_mb()
    n = 30
    for _ in range(n):
        write_pdf(PAGE, tmp_path, tmp_path / "doc.pdf")
    grown = _rss_mb() - before
    # a new FontConfiguration per document grew ~0.23 MB each (≈ 7 MB here); allocator noise is < 1 MB
    assert grown < 2.0, f"RSS grew {grown:.2f} MB over {n} documents ({grown / n:.3f} MB each)"
    assert (tmp_path / "doc.pdf").read_bytes().startswith(b"%PDF-")


def test_weasyprints_font_names_are_freed_and_the_pdf_is_the_same(tmp_path):
    """WeasyPrint 70's ``pdf/fonts.py`` never ``g_free``s the font name Pango makes for it (128 B
    per font per document; each chunk left behind pins a page of the worker's heap). After the
    renderer's set-up that module's call returns a string freed with it — 2000 calls grew the
    heap by ~290 KB before, by nothing now — and a document's bytes are the same either way."""
    import pytest

    from tests.worker.test_memory import heap_in_use  # glibc's heap in use after a collection and a trim

    try:
        heap_in_use()
    except (OSError, AttributeError):
        pytest.skip("no glibc mallinfo2")
    from weasyprint.pdf import fonts
    from weasyprint.text.ffi import ffi

    from axiscal.evaluation.report.weasyleaks import free_font_names

    font_config()
    assert free_font_names() is True and getattr(fonts.pango, "axiscal_frees_font_names", False)
    lib = fonts.pango._lib
    desc = ffi.gc(lib.pango_font_description_new(), lib.pango_font_description_free)
    lib.pango_font_description_set_family(desc, b"DejaVu Sans")
    lib.pango_font_description_set_style(desc, lib.PANGO_STYLE_ITALIC)
    for _ in range(50):  # warm: the heap's small bins exist
        ffi.string(fonts.pango.pango_font_description_to_string(desc))
    before = heap_in_use()
    names = {ffi.string(fonts.pango.pango_font_description_to_string(desc)) for _ in range(2000)}
    grown = heap_in_use() - before
    assert names == {b"DejaVu Sans Italic"}
    assert grown < 32 * 1024, f"the heap grew {grown} bytes over 2000 font names"

    page = PAGE.replace("<h1>", "<h1 style='font-style: italic'>")
    proxy = fonts.pango
    try:
        fonts.pango = lib  # WeasyPrint as it is
        plain = write_pdf(page, tmp_path, tmp_path / "plain.pdf").read_bytes()
    finally:
        fonts.pango = proxy
    assert write_pdf(page, tmp_path, tmp_path / "freed.pdf").read_bytes() == plain
