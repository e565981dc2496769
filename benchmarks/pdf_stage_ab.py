"""The certificate's WeasyPrint stage, two template trees side by side: CPU per document, interleaved.

The seed's program (``_common.seed_program``) runs once on the in-process simulator and is built
once (``build_artefacts``: its plots and the certificate context as the worker makes them). Then
this process renders that context's certificate ``--rounds`` times with each template tree in
turn (``render_html`` + ``write_pdf``, the worker's code; the order alternates every round) and
prints per tree the CPU per document (``time.process_time``: median, min–max — the collection of
the render's garbage at the end of ``write_pdf`` included), the median of the per-round ratios
to the first tree (robust to the load drifting during the run: both run in the same round), and
the PDF's size. The trees differ only in ``evaluation/report/templates``; ``render.py`` is the
working tree's for both. Used for the issue 16 goal 3 levers in NOTES.md.

    python benchmarks/pdf_stage_ab.py                  # main's templates vs the working tree's
    python benchmarks/pdf_stage_ab.py --before HEAD~2 --rounds 40
"""

from __future__ import annotations

import argparse
import asyncio
import gc
import io
import os
import statistics
import subprocess
import tarfile
import tempfile
import time
from pathlib import Path

from _common import free_port, seed_run_store

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = "evaluation/report/templates"


def templates_at(ref: str, into: Path) -> Path:
    """``evaluation/report/templates`` of git ``ref``, extracted under ``into``."""
    tar = subprocess.run(["git", "-C", str(ROOT), "archive", ref, TEMPLATES], check=True, capture_output=True).stdout
    with tarfile.open(fileobj=io.BytesIO(tar)) as t:
        t.extractall(into, filter="data")
    return into / TEMPLATES


def main(before: str, rounds: int) -> int:
    import axiscal.artefacts.build as build
    from axiscal.evaluation.report import render

    tmp = Path(tempfile.mkdtemp(prefix="axiscal-pdf-ab-"))
    run = asyncio.run(seed_run_store(tmp / "var", free_port()))
    captured = {}
    own = build.render_html

    def keep(ctx):  # the context build_artefacts renders, kept
        captured["ctx"] = ctx
        return own(ctx)

    build.render_html = keep
    render.warm_up()
    assert build.build_artefacts(run, sw="axiscal benchmark").error is None
    build.render_html = own
    pngs = {p.name: p.read_bytes() for p in run.glob("plot-*.png")}
    trees = {f"{before} templates": templates_at(before, tmp / "before"), "working tree": ROOT / TEMPLATES}

    def once(tree: Path, out: Path) -> float:
        render.TEMPLATES = tree
        render._environment.cache_clear()
        gc.collect()
        c = time.process_time()
        render.write_pdf(render.render_html(captured["ctx"]), run, out, images=pngs.__getitem__)
        return time.process_time() - c

    names = list(trees)
    for n in names:  # each tree's first document (its template compiled) is left out
        once(trees[n], tmp / f"{names.index(n)}.pdf")
    cpu: dict[str, list[float]] = {n: [] for n in names}
    for k in range(rounds):
        for n in (names if k % 2 == 0 else names[::-1]):
            cpu[n].append(once(trees[n], tmp / f"{names.index(n)}.pdf"))
    print(f"certificate of the seed run ({len(pngs)} plots), {rounds} rounds, {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}")
    for i, n in enumerate(names):
        xs = cpu[n]
        ratio = statistics.median(b / a for a, b in zip(cpu[names[0]], xs))
        print(f"  {n:<22} CPU s median {statistics.median(xs):.3f} ({min(xs):.3f}-{max(xs):.3f})  "
              f"per-round ratio {ratio:.3f}  PDF {(tmp / f'{i}.pdf').stat().st_size / 1024:.0f} KB")
    return 0


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", default="main", help="git ref whose templates are the first tree (default main)")
    ap.add_argument("--rounds", type=int, default=30)
    a = ap.parse_args()
    raise SystemExit(main(a.before, a.rounds))
