"""The worker's memory per certificate (issue 16 goal 4): nothing a build leaves behind grows.

Measured on glibc's heap in use (``mallinfo2().uordblks`` after ``gc.collect`` and
``malloc_trim``), not on RSS: native leaks of a few hundred bytes per text layout show there
at once and deterministically, where RSS moves in pages and arena steps. The whole path over
hundreds of artefact sets is ``benchmarks/bench_certificate.py`` (its Theil–Sen RSS slope).
"""

from __future__ import annotations

import ctypes
import gc

import pytest

from axiscal.evaluation.report.render import CSS, TEMPLATES, write_pdf
from axiscal.worker.pipeline import give_back_memory


class _MallInfo2(ctypes.Structure):
    _fields_ = [(f, ctypes.c_size_t) for f in
                ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost")]


def heap_in_use() -> int:
    """glibc's heap in use after a full collection and a trim (bytes)."""
    gc.collect()
    give_back_memory()
    libc = ctypes.CDLL("libc.so.6")
    libc.mallinfo2.restype = _MallInfo2
    return libc.mallinfo2().uordblks


def figures_page(rows: int = 25) -> str:
    """A page styled by the certificate's own stylesheet with its figures table (``td.num``)."""
    css = (TEMPLATES / CSS).read_text(encoding="utf-8")
    body = "".join(f"<tr><td class='desc'>figure {i}</td><td class='sym'>E{i}</td><td class='num'>{i * 1.234:.3f}</td></tr>"
                   for i in range(rows))
    return f"<html><head><style>{css}</style></head><body><table class='metrics'>{body}</table></body></html>"


def heap_growth_per_pdf(page: str, tmp_path, *, warm: int, n: int) -> float:
    """glibc heap in use gained per PDF of ``page`` after ``warm`` renders (the shared font
    configuration and its caches filled); skips where glibc's mallinfo2 is missing."""
    try:
        heap_in_use()
    except (OSError, AttributeError):
        pytest.skip("no glibc mallinfo2")
    for _ in range(warm):
        write_pdf(page, tmp_path, tmp_path / "warm.pdf")
    before = heap_in_use()
    for _ in range(n):
        write_pdf(page, tmp_path, tmp_path / "doc.pdf")
    return (heap_in_use() - before) / n


def test_the_certificate_stylesheet_leaves_nothing_behind_per_document(tmp_path):
    """WeasyPrint 70 leaks a Pango attribute and an attribute list for every text layout whose
    style asks for OpenType features (``font-variant-*``, ``font-feature-settings``: its
    ``Layout.setup`` makes a new ``pango_attr_font_features_new`` each time and never unrefs the
    list) — ~19 KiB per certificate from one ``tabular-nums``. The stylesheet asks for none."""
    per_doc = heap_growth_per_pdf(figures_page(), tmp_path, warm=3, n=8)
    # with tabular-nums: ~18 KiB per document of this page (25 figures); without: 1-2 KiB, of which
    # 128 bytes per font are WeasyPrint's (pdf/fonts.py never frees pango_font_description_to_string)
    assert per_doc < 5 * 1024, f"glibc heap grew {per_doc:.0f} bytes per document"


def test_list_markers_ask_for_no_font_features_either(tmp_path):
    """The same WeasyPrint 70 leak from its own user-agent stylesheet (``html5_ua.css``:
    ``::marker { font-variant-numeric: tabular-nums }``): one feature attribute and attribute
    list per list item's marker, ~0.65 KiB each (the certificate's compensation-file list has
    5 items: most of the ~3.9 KiB of glibc heap a certificate left behind). The certificate's
    stylesheet sets markers back to ``normal``; DejaVu Sans has no ``tnum``, so the bullets and
    the PDF bytes are the same. Measured with 20 items: 14.7 KiB per document before, 1.8–2.0 KiB after."""
    css = (TEMPLATES / CSS).read_text(encoding="utf-8")
    items = "".join(f"<li><code>file-{i}.csv</code>: table {i}</li>" for i in range(16))
    page = f"<html><head><style>{css}</style></head><body><ul class='note'>{items}</ul></body></html>"
    per_doc = heap_growth_per_pdf(page, tmp_path, warm=2, n=4)
    assert per_doc < 5 * 1024, f"glibc heap grew {per_doc:.0f} bytes per document of 16 list items"



async def test_the_warm_up_and_every_build_run_on_the_workers_one_build_thread(tmp_path):
    """Not on the event loop's thread pool (``asyncio.to_thread``): glibc gives each thread its
    own malloc arena, and builds hopping across the pool's threads grew the worker's RSS by
    ~20 MB over its 6 threads (15 MB more than on one thread) — the soak's unexplained +13 MB
    under load. Here the loop's pool is kept busy meanwhile, so a pool would use a new thread."""
    import asyncio
    import threading

    from axiscal.worker.service import BUILD_THREAD, Worker
    from tests.support.bus import KEYS

    w = Worker(KEYS, tmp_path / "var")
    release = threading.Event()
    busy = asyncio.ensure_future(asyncio.to_thread(release.wait, 5.0))  # the loop's pool: one thread taken
    try:
        first = await w._on_build_thread(threading.current_thread)
        second = await w._on_build_thread(threading.current_thread)
    finally:
        release.set()
        await busy
        w._build_thread.shutdown()
    assert first is second and first.name.startswith(BUILD_THREAD), (first.name, second.name)


def test_the_worker_process_freezes_its_warm_heap_and_a_hosted_worker_does_not(tmp_path):
    """``axiscal worker`` freezes what is alive after its warm-up (``gc.freeze``: full collections
    during a build skip the imports' ~160 000 objects; 4–13 % less CPU per certificate measured,
    benchmarks/NOTES.md); a worker inside another process (tests, the demo) leaves its host's
    collector alone."""
    from axiscal.worker.process import settings_from
    from axiscal.worker.service import freeze_warm_heap
    from axiscal.worker.settings import WorkerSettings

    assert settings_from(None, data_dir=str(tmp_path))[2].gc_freeze is True
    assert WorkerSettings().gc_freeze is False
    try:
        assert freeze_warm_heap() > 1000 and gc.get_freeze_count() > 1000
    finally:
        gc.unfreeze()


def test_giving_memory_back_releases_pyarrows_pool_too(monkeypatch):
    """After each build the worker trims glibc's heap and asks pyarrow's pool (mimalloc or
    jemalloc, outside glibc) to return what it keeps: 5.6 MB after a first build, ~0.1 MB after
    each later one (benchmarks/NOTES.md). Without pyarrow loaded nothing imports it."""
    import sys
    import types

    released = []
    pool = types.SimpleNamespace(release_unused=lambda: released.append(True))
    monkeypatch.setitem(sys.modules, "pyarrow", types.SimpleNamespace(default_memory_pool=lambda: pool))
    give_back_memory()
    assert released == [True]
    monkeypatch.delitem(sys.modules, "pyarrow")
    give_back_memory()
    assert "pyarrow" not in sys.modules and released == [True]
