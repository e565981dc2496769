"""Run ``axiscal daemon`` without a console window (pythonw.exe), logging to a file.

Windows, beside the MMI: pythonw.exe has no console, so ``sys.stdout`` and
``sys.stderr`` are ``None`` and the first log line would kill the daemon. This wrapper
points both at a log file before the daemon starts, and passes its arguments on:

    pythonw.exe axiscal_daemon.pyw --config C:\\ProgramData\\axiscal\\cell.toml

Log file: ``%AXISCAL_LOG_DIR%\\axiscal-daemon.log`` (default
``%ProgramData%\\axiscal\\logs``), rotated at start when it passes 10 MB (one old copy
kept as ``.1``). The exit status is the daemon's (2: a configuration mistake — read
the log). See deploy/windows/README.md for running it as a service (NSSM) or at logon.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

MAX_BYTES = 10 * 1024 * 1024


def log_dir() -> Path:
    if os.environ.get("AXISCAL_LOG_DIR"):
        return Path(os.environ["AXISCAL_LOG_DIR"])
    base = os.environ.get("ProgramData") or os.environ.get("PROGRAMDATA") or str(Path.home())
    return Path(base) / "axiscal" / "logs"


def open_log(name: str = "axiscal-daemon.log"):
    d = log_dir()
    d.mkdir(parents=True, exist_ok=True)
    path = d / name
    if path.exists() and path.stat().st_size > MAX_BYTES:
        os.replace(path, path.with_name(name + ".1"))
    return open(path, "a", encoding="utf-8", buffering=1)


def main(argv: list[str]) -> int:
    log = open_log()
    sys.stdout = sys.stderr = log
    from axiscal.clients.cli import cli

    try:
        cli.main(args=["daemon", *argv], prog_name="axiscal", standalone_mode=True)
    except SystemExit as exc:
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else 1)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
