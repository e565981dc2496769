"""The ``axiscal`` command line. Subcommands load lazily so ``axiscal analyze`` starts fast.

Each subcommand lives in its own module of this package; register it in ``COMMANDS``
as ``name: "module:attribute"`` (a click command).
"""

from __future__ import annotations

import importlib
import sys

import click

COMMANDS: dict[str, tuple[str, str]] = {
    # name: (module, short help shown by `axiscal --help` without importing the module)
    "analyze": ("axiscal.clients.cli.analyze:analyze", "Evaluate a points table or legacy export to ISO 230-2 / VDI 3441."),
    "schema": ("axiscal.clients.cli.schema:schema", "Write the JSON Schema files of the bus contract."),
    "sim": ("axiscal.daemon.sim.main:sim", "Run a loopback emulator of an instrument (ACS, attocube IDS)."),
    "daemon": ("axiscal.daemon.main:daemon", "Run the acquisition daemon (built-in simulated cell by default)."),
    "worker": ("axiscal.worker.main:worker", "Run the analysis worker (Parquet, results, plots, PDF)."),
    "report": ("axiscal.clients.cli.report:report", "Regenerate a run's results and certificate from its stored data."),
    "verify": ("axiscal.clients.cli.verify:verify", "Re-check a stored run: daemon signature, data digests, artefact hashes."),
    "gateway": ("axiscal.clients.gateway.main:gateway", "Serve the cell over HTTP: JSON API, live events and the web viewer."),
    "demo": ("axiscal.cell.demo:demo", "Start a simulated cell, run the seed's test program, print the figures."),
    "submit": ("axiscal.clients.cli.submit:submit", "Submit a job file (TOML/JSON) to a cell; --wait follows it to the end."),
    "status": ("axiscal.clients.cli.control:status", "Show a job's status, or the cell's (daemon, workers, axes, active jobs)."),
    "jobs": ("axiscal.clients.cli.control:jobs", "List the jobs a cell's daemon knows."),
    "cancel": ("axiscal.clients.cli.control:cancel", "Cancel a queued, held, running, paused or interrupted job."),
    "pause": ("axiscal.clients.cli.control:pause", "Pause a running ISO test before its next move."),
    "resume": ("axiscal.clients.cli.control:resume", "Resume a paused or interrupted job."),
    "results": ("axiscal.clients.cli.control:results", "Show a run's ISO 230-2 / VDI 3441 results."),
    "approve": ("axiscal.clients.cli.approve:approve", "Approve a run's draft certificate (approver role): it is issued."),
    "amend": ("axiscal.clients.cli.approve:amend", "Amend an issued certificate: a new number that replaces the old one."),
    "fetch": ("axiscal.clients.cli.control:fetch", "Download an artefact of a run (report.pdf, results.json, ...)."),
    "watch": ("axiscal.clients.cli.watch:watch", "Live terminal view: progress, ETA, axis, last point, environment, log."),
    "hold": ("axiscal.clients.cli.queue:hold", "Hold a queued job (the scheduler skips it; it keeps its place)."),
    "unhold": ("axiscal.clients.cli.queue:unhold", "Release a held job: it is queued again at its place."),
    "move": ("axiscal.clients.cli.queue:move", "Move a queued or held job up, down, to the front or back."),
    "rerun": ("axiscal.clients.cli.queue:rerun", "Queue a copy of a finished job as a new job."),
    "clear-queue": ("axiscal.clients.cli.queue:clear_queue", "Cancel every queued and held job."),
    "history": ("axiscal.clients.cli.queue:history", "Finished jobs with their runs' headline figures."),
    "credentials": ("axiscal.clients.cli.credentials:credentials", "Zenoh user/password credentials and the per-role access-control configs."),
    "release": ("axiscal.clients.cli.instruments:release", "Close the controller and interferometer connections for the vendors' tools (daemon stays up)."),
    "attach": ("axiscal.clients.cli.instruments:attach", "Reopen the controller and interferometer connections after a release."),
    "compare": ("axiscal.clients.cli.compare:compare", "Compare evaluated runs of one axis side by side in a PDF (figures, overlay, plots)."),
}


class LazyGroup(click.Group):
    def list_commands(self, ctx: click.Context) -> list[str]:
        return sorted(set(COMMANDS) | set(super().list_commands(ctx)))

    def get_command(self, ctx: click.Context, name: str) -> click.Command | None:
        if name in COMMANDS:
            target = COMMANDS[name][0]
            module, _, attr = target.partition(":")
            try:
                mod = importlib.import_module(module)
            except ModuleNotFoundError as exc:
                if exc.name == module:
                    return None  # registered but not built yet
                raise
            return getattr(mod, attr)
        return super().get_command(ctx, name)

    def format_commands(self, ctx: click.Context, formatter: click.HelpFormatter) -> None:
        rows = [(name, COMMANDS[name][1]) for name in sorted(COMMANDS) if self._exists(name)]
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    @staticmethod
    def _exists(name: str) -> bool:
        import importlib.util

        module = COMMANDS[name][0].partition(":")[0]
        try:
            return importlib.util.find_spec(module) is not None
        except ModuleNotFoundError:
            return False


@click.group(cls=LazyGroup, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="axiscal")
def cli() -> None:
    """axiscal: an ISO 230-2 calibration cell for linear axes."""


def main() -> None:
    if sys.argv[1:2] == ["analyze"]:  # a short-lived process of its own: its allocator and collector settings
        from .analyze import tune_process

        tune_process()
    cli()
