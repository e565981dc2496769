"""The certificate's tables of figures: a fixed layout with the column widths given (issue 16 goal 3),
and still no text that runs out of its cell or wraps where it did not — also with figures far larger
than the example's. Speed is measured in benchmarks (NOTES.md), not here."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

from axiscal.artefacts import build_artefacts

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "points-10x5.parquet"
#: the tables whose columns are given (templates/certificate.css, sections/uncertainty.html.j2)
FIXED = {"positions", "compensation", "iso-table", "vdi-table", "unc", "angles"}


@pytest.fixture(scope="module")
def certificate_html(tmp_path_factory) -> str:
    from axiscal.schemas.certificate import CertificateRecord
    from axiscal.store.certificate import write_certificate

    d = tmp_path_factory.mktemp("cert")
    shutil.copy(EXAMPLE, d / "points.parquet")
    write_certificate(d, CertificateRecord(number="AXC-TEST-000001", assigned_at="2026-01-01T00:00:00Z"))  # a draft: number top left
    r = build_artefacts(d, plots=[])
    assert r.error is None
    return (d / "report.html").read_text(encoding="utf-8")


def _huge(html: str) -> str:
    """The same certificate with every figure as wide as its format gets on a poor machine: µm to
    ±999.999 (3 decimals) and ±999.99 (2), corrections to −9.999999 mm, positions to 1234.5 mm."""
    html = re.sub(r"<td>−?\d+\.\d{3}</td>", "<td>−999.999</td>", html)
    html = re.sub(r'<td class="num">−?\d+\.\d{2}</td>', '<td class="num">−999.99</td>', html)
    html = re.sub(r"<td>−?\d\.\d{6}</td>", "<td>−9.999999</td>", html)
    return re.sub(r"<tr><td>\d+(\.\d)?</td>", "<tr><td>1234.5</td>", html)


def _tables(html: str):
    import weasyprint
    from weasyprint.formatting_structure import boxes

    doc = weasyprint.HTML(string=html, base_url="about:blank").render()
    for page in doc.pages:
        for b in page._page_box.descendants():
            if isinstance(b, boxes.TableBox):
                e = b.element
                name = e.get("id") or ("unc" if "unc" in (e.get("class") or "") else "")
                if not name and "metrics" in (e.get("class") or ""):
                    name = "angles"
                yield name, b


def _cells(table):
    from weasyprint.formatting_structure import boxes

    return [c for c in table.descendants() if isinstance(c, boxes.TableCellBox)]


def _lines(cell) -> list:
    from weasyprint.formatting_structure import boxes

    return [b for b in cell.descendants() if isinstance(b, boxes.LineBox)]


def _overflow_mm(cell) -> float:
    """How far the cell's text reaches past the cell's border box, in mm (0: inside)."""
    from weasyprint.formatting_structure import boxes

    right = cell.border_box_x() + cell.border_width()
    reach = max((t.position_x + t.width for t in cell.descendants() if isinstance(t, boxes.TextBox)), default=right)
    return max(0.0, reach - right) * 25.4 / 96


def test_the_tables_of_figures_are_laid_out_with_the_widths_given(certificate_html):
    """A fixed layout takes the widths from the <col>s instead of measuring every cell's text twice."""
    found = {name: t.style["table_layout"] for name, t in _tables(certificate_html) if name in FIXED}
    assert FIXED - {"angles"} <= set(found)  # the example has no pitch/yaw: no angles table (same rule as iso/vdi)
    assert set(found.values()) == {"fixed"}


@pytest.mark.parametrize("variant", ["example", "huge figures"])
def test_no_figure_runs_out_of_its_cell_or_wraps(certificate_html, variant):
    html = certificate_html if variant == "example" else _huge(certificate_html)
    if variant != "example":
        assert html.count("−999.999") > 100 and "1234.5" in html
    checked = 0
    for name, table in _tables(html):
        if name not in FIXED:
            continue
        for cell in _cells(table):
            text = " ".join(cell.element.itertext()) if cell.element is not None else ""
            assert _overflow_mm(cell) < 0.05, (name, text)
            if name == "unc" and cell.element.get("class") == "name" or "desc" in (cell.element.get("class") or ""):
                continue  # a label may wrap, as it did
            assert len(_lines(cell)) <= 1, (name, text)
            checked += 1
    assert checked > 250


def test_the_page_margin_boxes_have_their_widths_given_and_one_line_each(certificate_html):
    """The certificate number (top left) and the page number (bottom right) have their widths given, so
    WeasyPrint does not measure every page's header and footer texts to share the width; the other box of each
    pair takes the rest, and every text still fits on one line (also a long run id and software version)."""
    import weasyprint
    from weasyprint.formatting_structure import boxes

    long = certificate_html.replace("Certificate AXC-TEST-000001", "Certificate AXC-TEST-LABORATORY-2026-000001")
    long = re.sub(r"run r[0-9A-Za-z\-]+", "run r20261215-153315-X-4113-long-long", long, count=1)
    for html in (certificate_html, long):
        page = weasyprint.HTML(string=html, base_url="about:blank").render().pages[0]._page_box
        got = {b.at_keyword: b for b in page.children if isinstance(b, boxes.MarginBox)}
        assert {"@top-left", "@top-right", "@bottom-left", "@bottom-right"} <= set(got)
        width = page.width  # the page area inside its margins
        assert got["@top-left"].margin_width() == pytest.approx(0.4 * width)
        assert got["@bottom-right"].margin_width() == pytest.approx(0.2 * width)
        for b in got.values():
            assert len([x for x in b.descendants() if isinstance(x, boxes.LineBox)]) == 1, b.at_keyword
