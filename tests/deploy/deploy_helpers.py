"""Helpers of the deploy tests: credentials rendered from the shipped template, a daemon using them,
raw Zenoh sessions that authenticate as a given user."""

from __future__ import annotations

import asyncio
import json
import time
from pathlib import Path

import msgspec
import zenoh

from axiscal.clients.cli.credentials import add_user, render_all
from axiscal.daemon.config import CellConfig, SimAxisConfig, default_config
from axiscal.schemas import DwellCapture, IsoTestJob, JobRequest, Keys, RunEvent, TargetList, TestProgram, encode

REPO = Path(__file__).resolve().parents[2]
DEPLOY = REPO / "deploy"
TEMPLATE = DEPLOY / "zenoh" / "acl-template.json5"


def make_credentials(tmp: Path, users: dict[str, str]) -> dict[str, Path]:
    """Users (name → role) with random passwords; returns name → its rendered Zenoh config."""
    cred = tmp / "secrets" / "credentials.txt"
    for user, role in users.items():
        add_user(cred, user, role)
    render_all(cred, template=TEMPLATE)
    return {u: cred.parent / f"zenoh-{u}.json5" for u in users}


def cell_config(data_dir: Path, port: int, *, cell: str = "cell1", zenoh_file: Path | None = None,
                connect: list[str] | None = None, time_scale: float = 1000.0) -> CellConfig:
    cfg = default_config()
    zen = msgspec.structs.replace(cfg.zenoh, listen=[f"tcp/127.0.0.1:{port}"], connect=list(connect or []),
                                  multicast_scouting=False, config_file=str(zenoh_file) if zenoh_file else None)
    return msgspec.structs.replace(cfg, cell=cell, data_dir=str(data_dir), time_scale=time_scale, zenoh=zen,
                                   axes={"X": SimAxisConfig(home_on_start=False)})


def session(endpoint: str, config_file: Path | None = None, *, mode: str = "client",
            user: str | None = None, password: str | None = None) -> zenoh.Session:
    cfg = zenoh.Config.from_file(str(config_file)) if config_file else zenoh.Config()
    cfg.insert_json5("mode", json.dumps(mode))
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("scouting/multicast/enabled", "false")
    if user is not None:
        cfg.insert_json5("transport/auth/usrpwd", json.dumps({"user": user, "password": password}))
    return zenoh.open(cfg)


def replies(s: zenoh.Session, key: str, payload: bytes | None = None, timeout: float = 2.0) -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in s.get(key, payload=payload, timeout=timeout) if r.ok is not None]


def alive(s: zenoh.Session, key: str, timeout: float = 1.0) -> list[str]:
    return [str(r.ok.key_expr) for r in s.liveliness().get(key, timeout=timeout) if r.ok is not None]


async def wait_alive(s: zenoh.Session, key: str, timeout: float = 20.0) -> None:
    deadline = time.monotonic() + timeout
    while not await asyncio.to_thread(alive, s, key):
        if time.monotonic() > deadline:
            raise AssertionError(f"no liveliness token {key}")
        await asyncio.sleep(0.1)


def quick_test(axis: str = "X") -> JobRequest:
    """A 3-target × 2-run linear ISO test: a few seconds of simulated time."""
    program = TestProgram(axis=axis, targets=TargetList(positions_mm=[20.0, 50.0, 80.0]), runs=2, sequence="linear",
                          capture=DwellCapture(settle_s=0.2, dwell_s=0.5, samples=5))
    return JobRequest(job=IsoTestJob(program=program), client="deploy-test")


class Events:
    """Run events of one subscriber, bridged into the loop."""

    def __init__(self, s: zenoh.Session, keys: Keys):
        self.loop = asyncio.get_running_loop()
        self.events: list = []
        self._dec = msgspec.msgpack.Decoder(RunEvent)
        self.sub = s.declare_subscriber(keys.run_events("*"), zenoh.handlers.Callback(self._on, lambda: None))

    def _on(self, sample: zenoh.Sample) -> None:
        try:
            ev = self._dec.decode(sample.payload.to_bytes())
        except msgspec.DecodeError:
            ev = ("undecodable", sample.payload.to_bytes())
        self.loop.call_soon_threadsafe(self.events.append, ev)

    async def wait(self, pred, timeout: float = 30.0) -> list:
        deadline = time.monotonic() + timeout
        while not pred(self.events):
            if time.monotonic() > deadline:
                raise AssertionError(f"timed out; {len(self.events)} events: {[type(e).__name__ for e in self.events[-5:]]}")
            await asyncio.sleep(0.05)
        return self.events


__all__ = ["DEPLOY", "Events", "REPO", "TEMPLATE", "alive", "cell_config", "encode", "make_credentials",
           "quick_test", "replies", "session", "wait_alive"]
