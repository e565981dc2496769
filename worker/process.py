"""The ``axiscal worker`` process: its options and the cell config → :class:`WorkerSettings`
→ a :class:`Worker` running until SIGINT / SIGTERM (a certificate being written is finished
first). Bad input — an unreadable config, a bad cell or worker id, an unknown plot, a
missing Zenoh file — is one line on stderr and exit 2, as is a start that fails.
"""

from __future__ import annotations

import asyncio
import logging
import sys
from collections.abc import Sequence
from pathlib import Path

from axiscal.bus.session import BusError
from axiscal.bus.signals import Signals
from axiscal.evaluation.errors import InputError
from axiscal.artefacts import parse_plots
from axiscal.artefacts.seal import Sealer
from axiscal.schemas import Keys
from axiscal.schemas.cellconfig import ConfigError, load_site
from axiscal.store.lock import OwnerError
from axiscal.store.seals import SealError

from .service import Worker
from .settings import WorkerSettings, any_port, default_worker_id, own_zenoh_config

EXIT_OK, EXIT_USAGE = 0, 2


class BadStart(Exception):
    """One line for the operator; the process exits 2."""


def settings_from(config_path: str | None, *, connect: Sequence[str] = (), listen: Sequence[str] = (),
                  zenoh_config: str | None = None, data_dir: str | None = None, cell: str | None = None,
                  worker_id: str | None = None, plots: str | None = None,
                  rescan: float = 10.0, plot_processes: int | None = None) -> tuple[Keys, str, WorkerSettings]:
    """(keys, data dir, settings) from the options; :class:`BadStart` names what is wrong.

    Endpoints default to the cell config's (connect to what the daemon listens on), and the
    worker listens on the daemon's hosts at a free port (:func:`.settings.any_port`)."""
    try:
        site = load_site(config_path)
    except ConfigError as exc:
        raise BadStart(str(exc)) from None
    try:
        keys = Keys(cell or site.cell, site.prefix)
        if worker_id:
            keys.worker_alive(worker_id)
    except ValueError as exc:
        raise BadStart(str(exc)) from None
    try:
        plot_list = parse_plots(plots)
    except InputError as exc:
        raise BadStart(f"--plots: {exc}") from None
    try:
        zenoh_file = own_zenoh_config(zenoh_config, site.zenoh.config_file)
    except ValueError as exc:
        raise BadStart(str(exc)) from None
    try:  # the key pair once, at start: a bad file is one line and exit 2, not a failed approval later
        seal = Sealer.load(site.signing, Path(config_path).resolve().parent) if site.signing and config_path else None
    except SealError as exc:
        raise BadStart(f"[signing]: {exc}") from None
    settings = WorkerSettings(
        connect=list(connect) or list(site.zenoh.connect) + list(site.zenoh.listen),
        listen=list(listen) or [any_port(e) for e in site.zenoh.listen], zenoh_config_file=zenoh_file,
        worker_id=worker_id or default_worker_id(), rescan_s=rescan, plots=plot_list,
        public_keys={keys.cell: site.public_key} if site.public_key else {}, certificate=site.certificate, seal=seal,
        plot_processes=plot_processes or 0, gc_freeze=True)
    return keys, data_dir or site.data_dir, settings


def run(config_path: str | None = None, *, log_level: str = "info", **options) -> int:
    """The process's exit status: 0 after a signal, 2 for bad input or a failed start."""
    try:
        keys, data_dir, settings = settings_from(config_path, **options)
    except BadStart as exc:
        return _say(str(exc))
    configure_logging(log_level)
    return asyncio.run(_serve(Worker(keys, data_dir, settings)))


#: libraries whose INFO lines say nothing an operator needs: WeasyPrint logs ~40 lines of
#: "progress" per certificate (issue 15 item 5), fontTools its subsetting, zenoh its links
QUIET_LOGGERS = ("zenoh", "fontTools", "weasyprint", "weasyprint.progress")


def configure_logging(log_level: str = "info") -> None:
    """The worker's log: our INFO lines (one per run built, failures with their reason); the
    libraries above only from WARNING up, whatever ``--log-level`` says below that."""
    logging.basicConfig(level=getattr(logging, log_level.upper()), format="%(asctime)s %(levelname)s %(name)s: %(message)s",
                        stream=sys.stderr)
    for name in QUIET_LOGGERS:
        logging.getLogger(name).setLevel(max(logging.WARNING, logging.getLogger().level))


async def _serve(w: Worker) -> int:
    signals = Signals()
    try:
        await w.start()
    except BusError as exc:
        return _say(f"cannot open the Zenoh session: {exc}")
    except (OwnerError, OSError) as exc:  # start() has let go of everything it took
        return _say(f"cannot start: {exc}")
    await signals.serve(w.stop)
    return EXIT_OK


def _say(message: str) -> int:
    print(f"axiscal worker: {message}", file=sys.stderr)
    return EXIT_USAGE
