"""A simulated cell for the client tests: in-process daemon, or daemon + worker subprocesses."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import tomli_w

from axiscal.daemon.config import CellConfig, SimAxisConfig, default_config
from axiscal.daemon.service import Daemon

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def cell_config(data_dir: Path, port: int, time_scale: float = 2000.0) -> CellConfig:
    cfg = default_config()
    zen = msgspec.structs.replace(cfg.zenoh, listen=[f"tcp/127.0.0.1:{port}"], connect=[], multicast_scouting=False)
    return msgspec.structs.replace(cfg, data_dir=str(data_dir), time_scale=time_scale, zenoh=zen,
                                   axes={"X": SimAxisConfig(home_on_start=False)})


class InProcessCell:
    """The daemon inside the test's event loop (fast to start, no worker)."""

    def __init__(self, tmp_path: Path, port: int, time_scale: float = 2000.0):
        self.config = cell_config(tmp_path / "var", port, time_scale)
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.data_dir = tmp_path / "var"

    async def __aenter__(self) -> "InProcessCell":
        self.daemon = Daemon(self.config)
        await self.daemon.start()
        return self

    async def __aexit__(self, *exc) -> None:
        await self.daemon.stop()


def _drop_none(doc):
    """TOML has no null: an optional key left out means its default (None)."""
    if isinstance(doc, dict):
        return {k: _drop_none(v) for k, v in doc.items() if v is not None}
    if isinstance(doc, list):
        return [_drop_none(v) for v in doc]
    return doc


def axiscal_cmd() -> list[str]:
    exe = Path(sys.executable).with_name("axiscal")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "axiscal.clients.cli"]


class CellProcesses:
    """``axiscal daemon`` (and ``axiscal worker`` when asked) as subprocesses on one port."""

    def __init__(self, tmp_path: Path, port: int, time_scale: float = 2000.0):
        self.tmp_path = tmp_path
        self.endpoint = f"tcp/127.0.0.1:{port}"
        self.data_dir = tmp_path / "var"
        self.config_path = tmp_path / "cell.toml"
        cfg = cell_config(self.data_dir, port, time_scale)
        self.config_path.write_text(tomli_w.dumps(_drop_none(msgspec.to_builtins(cfg))), encoding="utf-8")
        self.procs: list[subprocess.Popen] = []

    def _spawn(self, args: list[str], log_name: str) -> subprocess.Popen:
        p = subprocess.Popen(axiscal_cmd() + args, stdout=subprocess.DEVNULL, stderr=open(self.tmp_path / log_name, "ab"),
                             env={**os.environ, "PYTHONUNBUFFERED": "1"})
        self.procs.append(p)
        return p

    def start_daemon(self) -> None:
        self._spawn(["daemon", "--config", str(self.config_path), "--log-level", "info"], "daemon.log")

    def start_worker(self) -> None:
        self._spawn(["worker", "--config", str(self.config_path), "--connect", self.endpoint], "worker.log")

    def wait_up(self, worker: bool = False, timeout: float = 30.0) -> None:
        from axiscal.clients import NoDaemon, SyncCell

        deadline = time.monotonic() + timeout
        while True:
            try:
                with SyncCell(self.endpoint, timeout_s=2.0) as c:
                    if not worker or c.workers():
                        return
            except NoDaemon:
                pass
            for p in self.procs:
                if p.poll() is not None:
                    logs = "".join(f.read_text() for f in self.tmp_path.glob("*.log"))
                    raise AssertionError(f"{p.args[1]} exited with {p.returncode}:\n{logs}")
            if time.monotonic() > deadline:
                raise AssertionError("the cell did not come up")
            time.sleep(0.2)

    def stop(self) -> None:
        for p in reversed(self.procs):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(self.procs):
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait(5)
