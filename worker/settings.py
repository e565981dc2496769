"""What one worker process is told (:class:`WorkerSettings`), and the Zenoh choices made for it.

A worker shares the cell's config file with its daemon but is a different Zenoh
participant: it listens on a free port of the daemon's interfaces, takes the mode of its
own config file, and never starts from the daemon's access-control listener file.
"""

from __future__ import annotations

import json
import os
import re
import socket
from dataclasses import dataclass, field
from pathlib import Path

import zenoh

from axiscal.artefacts.seal import Sealer
from axiscal.schemas.certificate import CertificateSettings

WORKER_CONFIG = "zenoh-worker.json5"  # what `axiscal credentials init` writes for the worker


def default_worker_id() -> str:
    """``<host>-<pid>``: unique on a plant network, readable in ``worker/<id>/alive``."""
    host = re.sub(r"[^A-Za-z0-9_.\-]", "-", socket.gethostname()) or "host"
    return f"{host}-{os.getpid()}"


@dataclass
class WorkerSettings:
    connect: list[str] = field(default_factory=lambda: ["tcp/127.0.0.1:7447"])
    listen: list[str] = field(default_factory=list)
    zenoh_config_file: str | None = None
    worker_id: str = field(default_factory=default_worker_id)
    rescan_s: float = 10.0
    plots: list[str] | None = None  # None: what each run's program asks for
    warm_up: bool = True
    #: after the warm-up, move every object alive then (modules, fonts, caches) out of the
    #: collector's sight (``gc.freeze``; :func:`.service.freeze_warm_heap`): each full collection
    #: during a build then scans the build's objects only. The ``axiscal worker`` process does
    #: (:mod:`.process`); a worker inside another process (tests, the demo) does not freeze its host
    gc_freeze: bool = False
    #: processes drawing a certificate's plots side by side (artefacts.plotpool; issue 16); 0: drawn in the
    #: worker, one after the other (the default: on a loaded 2-core machine the pool measured no gain)
    plot_processes: int = 0
    #: configured (pinned) public keys, cell name → hex; other cells: trust on first use
    public_keys: dict[str, str] = field(default_factory=dict)
    #: trust-on-first-use file (default ``<data-dir>/known_cells.json``)
    known_cells: str | None = None
    backoff_max_s: float = 600.0  # longest wait before a failed run is tried again
    certificate: CertificateSettings = field(default_factory=CertificateSettings)  # number prefix, counter, lab (issue 14)
    seal: Sealer | None = None  # the [signing] key pair, loaded at start: signs issued certificates (issue 14 item 8)


def _config_value(config_file: str, key: str):
    """``key`` of a Zenoh JSON5 config file, or None when the file cannot be read (the
    session start reports that, with the file's name)."""
    try:
        return json.loads(zenoh.Config.from_file(config_file).get_json(key))
    except (zenoh.ZError, OSError, ValueError):
        return None


def session_mode(config_file: str | None) -> str:
    """The Zenoh config file's mode, else peer: a plant worker is a client of the router
    (Zenoh >= 1.9 routers do not forward between peers; deploy/zenoh/client-to-router.json5)."""
    mode = _config_value(config_file, "mode") if config_file else None
    return mode if mode in ("peer", "client") else "peer"


def own_zenoh_config(explicit: str | None, cell_file: str | None) -> str | None:
    """The worker's Zenoh config: ``explicit``, else the cell config's — unless that is the
    daemon's listener file with ``access_control``, which names the daemon's credentials and
    an ACL that would deny the worker every message from the daemon (Zenoh learns a remote's
    user only on the accepting side, so the daemon is an unknown subject to a connecting worker:
    the worker logged "up" and never saw it). Then ``zenoh-worker.json5`` beside it.
    ValueError when that file is missing."""
    if explicit:
        return explicit
    acl = _config_value(cell_file, "access_control") if cell_file else None
    if not (isinstance(acl, dict) and acl.get("enabled")):
        return cell_file
    beside = Path(cell_file).with_name(WORKER_CONFIG)
    if beside.is_file():
        return str(beside)
    raise ValueError(f"{cell_file} is the daemon's access-control config, not the worker's: give the worker its own "
                     f"with --zenoh-config ({WORKER_CONFIG} from 'axiscal credentials init', expected at {beside})")


def any_port(endpoint: str) -> str:
    """``tcp/127.0.0.1:7447`` → ``tcp/127.0.0.1:0``: the daemon's interface, a free port.

    Peers do not forward for each other, so a client that connects to the daemon reaches
    the worker's queryables only through a link of its own, which gossip scouting makes
    to the endpoint the worker listens on."""
    head, sep, tail = endpoint.rpartition(":")
    return f"{head}:0" if sep and tail.split("#")[0].isdigit() else endpoint
