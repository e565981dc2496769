"""Clients of a cell: the async Python API (:class:`Cell`), its blocking facade
(:class:`SyncCell`), job-file loading, and the typed errors; the CLI lives in ``cli``.

Nothing is imported until it is used (PEP 562 ``__getattr__``): ``axiscal analyze``
runs in this package's ``cli`` and needs neither the bus client nor asyncio — importing
them eagerly cost the command a third of its start (issue 16). Nothing from the daemon
or the evaluation.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from axiscal.schemas.lazy import lazy_exports

if TYPE_CHECKING:
    from .client import DEFAULT_ENDPOINT, FINAL_STATES, Cell, Subscription, client_config
    from .errors import (BadReply, CertificateRefused, ClientError, ClientTimeout, ControlRefused, ForgedData,
                         InstrumentsRefused, InstrumentsUnreachable, JobFileError, JobRejected, NoDaemon, NotFound,
                         NotPermitted, NoWorker, outcome)
    from .jobfile import JobSource, load_job, read_job_file, request_from_dict
    from .sync import SyncCell

#: public name -> the module of this package that defines it
_HOME = {
    **dict.fromkeys(("DEFAULT_ENDPOINT", "FINAL_STATES", "Cell", "Subscription", "client_config"), ".client"),
    **dict.fromkeys(("BadReply", "CertificateRefused", "ClientError", "ClientTimeout", "ControlRefused", "ForgedData",
                     "InstrumentsRefused", "InstrumentsUnreachable", "JobFileError", "JobRejected", "NoDaemon", "NotFound", "NotPermitted", "NoWorker", "outcome"),
                    ".errors"),
    **dict.fromkeys(("JobSource", "load_job", "read_job_file", "request_from_dict"), ".jobfile"),
    "SyncCell": ".sync",
}


__getattr__, __dir__, _ = lazy_exports(__name__, _HOME, globals())


__all__ = [
    "BadReply",
    "Cell",
    "CertificateRefused",
    "ClientError",
    "ClientTimeout",
    "ControlRefused",
    "DEFAULT_ENDPOINT",
    "FINAL_STATES",
    "ForgedData",
    "InstrumentsRefused",
    "InstrumentsUnreachable",
    "JobFileError",
    "JobRejected",
    "JobSource",
    "NoDaemon",
    "NoWorker",
    "NotFound",
    "NotPermitted",
    "Subscription",
    "SyncCell",
    "client_config",
    "outcome",
    "load_job",
    "read_job_file",
    "request_from_dict",
]
