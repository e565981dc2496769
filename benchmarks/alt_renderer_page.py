"""A measurement for a decision, not product code (issue 16 goal 3): the certificate's heaviest page
— the environment plot, the per-position results, the compensation table, the draft mark, header and
footer — rendered by WeasyPrint (the certificate's own HTML and CSS, those sections only, through
``render.write_pdf``) and by ReportLab platypus (the same content and data, DejaVu fonts, the same
sizes; a close copy, not pixel-identical), CPU per document, interleaved, in one process.

    pip install reportlab   # not a dependency of axiscal
    python benchmarks/alt_renderer_page.py [repeats]   # ~1 min; writes /tmp/axiscal-alt-page-{weasy,rl}.pdf
"""
import asyncio, gc, io, os, re, statistics, sys, tempfile, time
from pathlib import Path

from _common import free_port, seed_run_store

try:
    import reportlab  # noqa: F401
except ImportError:
    raise SystemExit("SKIP: reportlab is not installed (pip install reportlab)") from None

from axiscal.artefacts import build_artefacts
from axiscal.evaluation.report import render, warm_up

rd = asyncio.run(seed_run_store(Path(tempfile.mkdtemp(prefix="axiscal-alt-")) / "var", free_port()))
warm_up()
assert build_artefacts(rd, sw="axiscal benchmark").error is None
rd = str(rd)
full = (Path(rd) / "report.html").read_text(encoding="utf-8")
head, body = full.split("<body>", 1)
secs = [re.search(p, body, re.S).group(0) for p in (r'<div class="draft-mark".*?</div>', r'<figure class="plot">\s*<img src="plot-environment.png".*?</figure>',
        r'<section class="block table-section">.*?</section>', r'<section class="block comp-section">.*?</section>')]
page_html = head + "<body>" + "\n".join(secs) + "</body></html>"

from reportlab.lib import colors
from reportlab.lib.pagesizes import A4
from reportlab.lib.styles import ParagraphStyle
from reportlab.lib.units import mm
from reportlab.pdfbase import pdfmetrics
from reportlab.pdfbase.ttfonts import TTFont
from reportlab.platypus import Image, KeepTogether, Paragraph, SimpleDocTemplate, Spacer, Table, TableStyle
F = "/usr/share/fonts/truetype/dejavu/"
pdfmetrics.registerFont(TTFont("DejaVu", F + "DejaVuSans.ttf"))
pdfmetrics.registerFont(TTFont("DejaVu-Bold", F + "DejaVuSans-Bold.ttf"))
pdfmetrics.registerFont(TTFont("DejaVuMono", F + "DejaVuSansMono.ttf"))
from reportlab.lib.fonts import addMapping
addMapping("DejaVu", 0, 0, "DejaVu"); addMapping("DejaVu", 1, 0, "DejaVu-Bold")

def cells(tr):
    return [re.sub(r"<sub>(.*?)</sub>", r"<sub>\1</sub>", c) for c in re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", tr, re.S)]
pos = secs[2]; comp = secs[3]
pos_rows = [cells(tr) for tr in re.findall(r"<tr>(.*?)</tr>", pos, re.S)]
comp_rows = [cells(tr) for tr in re.findall(r"<tr>(.*?)</tr>", comp, re.S)]
lead = re.search(r'<p class="note lead">(.*?)</p>', comp, re.S).group(1)
items = re.findall(r"<li>(.*?)</li>", comp, re.S)
caption = re.search(r"<figcaption>(.*?)</figcaption>", secs[1], re.S).group(1)
h2 = ParagraphStyle("h2", fontName="DejaVu-Bold", fontSize=10, textColor=colors.HexColor("#123a66"), spaceBefore=4 * mm, spaceAfter=1.5 * mm)
note = ParagraphStyle("note", fontName="DejaVu", fontSize=7.5, leading=7.5 * 1.3, textColor=colors.HexColor("#555555"))
cell = ParagraphStyle("cell", fontName="DejaVu", fontSize=7.5, leading=7.5 * 1.3, alignment=2)
cap = ParagraphStyle("cap", parent=note, alignment=1, textColor=colors.HexColor("#444444"))
png = open(rd + "/plot-environment.png", "rb").read()

def grid(rows, widths=None):
    data = [[Paragraph(c, cell) for c in r] for r in rows]  # <sub> needs a Paragraph, as the HTML's
    t = Table(data, colWidths=widths, repeatRows=1, hAlign="LEFT")
    t.setStyle(TableStyle([("BACKGROUND", (0, 0), (-1, 0), colors.HexColor("#e8eef5")),
                           ("LINEBELOW", (0, 0), (-1, 0), 0.6, colors.HexColor("#123a66")),
                           ("LINEBELOW", (0, 1), (-1, -1), 0.3, colors.HexColor("#e2e2e2")),
                           ("LEFTPADDING", (0, 0), (-1, -1), 1 * mm), ("RIGHTPADDING", (0, 0), (-1, -1), 1 * mm),
                           ("TOPPADDING", (0, 0), (-1, -1), 0.5 * mm), ("BOTTOMPADDING", (0, 0), (-1, -1), 0.5 * mm)]))
    return t

def on_page(c, doc):
    c.saveState()
    c.setFont("DejaVu", 7); c.setFillColor(colors.HexColor("#666666"))
    c.drawRightString(A4[0] - 16 * mm, A4[1] - 10 * mm, "Positioning accuracy certificate · run r…")
    c.drawString(16 * mm, A4[1] - 10 * mm, "Certificate AXC-BENCH-000001 (draft)")
    c.drawRightString(A4[0] - 16 * mm, 10 * mm, f"Page {doc.page} of 7")
    c.setFont("DejaVu-Bold", 40); c.setFillColor(colors.Color(200 / 255, 30 / 255, 30 / 255, alpha=0.18))
    c.translate(A4[0] / 2, A4[1] * 0.55); c.rotate(35); c.drawCentredString(0, 0, "DRAFT — not approved")
    c.restoreState()

def reportlab_pdf():
    out = io.BytesIO()
    doc = SimpleDocTemplate(out, pagesize=A4, leftMargin=16 * mm, rightMargin=16 * mm, topMargin=16 * mm, bottomMargin=18 * mm)
    w = A4[0] - 32 * mm
    story = [Image(io.BytesIO(png), width=w, height=w * 403 / 871), Paragraph(caption, cap),
             KeepTogether([Paragraph("Per-position results (µm)", h2), grid(pos_rows, [w / len(pos_rows[0])] * len(pos_rows[0]))]),
             KeepTogether([Paragraph("Compensation table", h2), Paragraph(lead, note)] + [Paragraph("• " + re.sub(r"<code>(.*?)</code>", r'<font face="DejaVuMono">\1</font>', i), note) for i in items]
                          + [grid(comp_rows, [0.3 * w, 0.3 * w])])]
    doc.build(story, onFirstPage=on_page, onLaterPages=on_page)
    return out.getvalue()

def weasy_pdf():
    render.write_pdf(page_html, rd, "/tmp/axiscal-alt-page-weasy.pdf")

open("/tmp/axiscal-alt-page-rl.pdf", "wb").write(reportlab_pdf()); weasy_pdf()
n = int(sys.argv[1]) if len(sys.argv) > 1 else 10
res = {"WeasyPrint (this page)": [], "ReportLab platypus (this page)": []}
for i in range(n):
    for k, f in (("WeasyPrint (this page)", weasy_pdf), ("ReportLab platypus (this page)", reportlab_pdf)):
        gc.collect(); c = time.process_time(); f(); res[k].append(time.process_time() - c)
for k, xs in res.items():
    print(f"{k:32} CPU s median {statistics.median(xs):.4f} min {min(xs):.4f} max {max(xs):.4f}")
a, b = (statistics.median(v) for v in res.values())
print(f"ratio WeasyPrint / ReportLab (median): {a / b:.1f}   load {os.getloadavg()[0]:.1f}")
