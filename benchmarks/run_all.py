"""Run every benchmark script in this folder (``bench_*.py``, one after the other) and print all tables.

Each script runs as its own process with its default options (the machine is shared:
running them one at a time keeps their numbers honest); its output is printed under a
heading, and a last table says how long each took and whether it exited cleanly.

    python benchmarks/run_all.py                     # everything, a few minutes
    python benchmarks/run_all.py --only stream,stability
    python benchmarks/run_all.py --skip analyze > benchmarks/RESULTS.out
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def scripts(only: set[str], skip: set[str]) -> list[Path]:
    found = sorted(HERE.glob("bench_*.py"))
    name = lambda p: p.stem.removeprefix("bench_")  # noqa: E731
    return [p for p in found if (not only or name(p) in only) and name(p) not in skip]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default="", help="comma list of benchmark names (the part after bench_)")
    ap.add_argument("--skip", default="", help="comma list of benchmark names to leave out")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds one benchmark may take")
    a = ap.parse_args(argv)
    split = lambda s: {x.strip() for x in s.split(",") if x.strip()}  # noqa: E731
    todo = scripts(split(a.only), split(a.skip))
    if not todo:
        print("no benchmark matches", file=sys.stderr)
        return 2
    summary = []
    for path in todo:
        print(f"\n# {path.name}\n", flush=True)
        t0 = time.monotonic()
        try:
            proc = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, timeout=a.timeout)
            out, code = proc.stdout, proc.returncode
            if code != 0:
                out += "\n" + proc.stderr[-3000:]
        except subprocess.TimeoutExpired:
            out, code = f"(did not finish within {a.timeout:g} s)", -1
        print(out.rstrip(), flush=True)
        summary.append((path.name, time.monotonic() - t0, code))
    print("\n# summary\n")
    print("| benchmark | time (s) | exit |")
    print("|---|---:|---:|")
    for name, secs, code in summary:
        print(f"| {name} | {secs:.0f} | {code} |")
    return 0 if all(code == 0 for _, _, code in summary) else 1


if __name__ == "__main__":
    sys.exit(main())
