"""``axiscal watch``: a live terminal view of a cell (rich Live).

Shows the active run's progress bar and ETA (wall clock, from the daemon's estimate
and the run's time scale), every axis' position and flags, the last captured point,
the environment and the tail of the log. It joins a run in the middle: the job list
gives the progress, the journal replay the last point. Ctrl-C leaves cleanly (exit 0).
"""

from __future__ import annotations

import asyncio
import collections
import time
from dataclasses import dataclass, field
from typing import Any

import click

from .clientopts import EXIT_HELP, EXIT_OK, CellTarget, cell_options, run

LOG_TAIL = 8
REFRESH_HZ = 4


@dataclass
class WatchState:
    """Everything the view shows, updated from the subscriptions."""

    cell: str
    endpoint: str
    job_id: str | None = None
    job_kind: str = ""
    job_state: str = ""
    run_id: str | None = None
    points_done: int = 0
    points_total: int = 0
    eta_wall_s: float | None = None
    time_scale: float = 1.0
    run_status: str | None = None
    run_reason: str = ""
    axes: dict[str, Any] = field(default_factory=dict)
    last_point: Any = None
    env: Any = None
    log: collections.deque = field(default_factory=lambda: collections.deque(maxlen=LOG_TAIL))
    started: float = field(default_factory=time.monotonic)

    def on_event(self, ev: Any) -> None:
        from axiscal.schemas import Paused, PointCaptured, Progress, Resumed, RunStart, RunStop

        if isinstance(ev, RunStart):
            self.run_id, self.job_id = ev.run_id, ev.job_id
            self.time_scale = ev.time_scale or 1.0
            self.points_total = sum(1 for m in ev.plan if m.capture)
            self.points_done = 0 if not ev.resumed else self.points_done
            self.run_status, self.run_reason, self.job_state, self.job_kind = None, "", "running", "iso230-2"
            self.eta_wall_s = None
        elif ev.run_id != self.run_id and self.run_id is not None and self.run_status is None:
            return  # another run's late message while one is followed
        elif isinstance(ev, PointCaptured):
            self.run_id = ev.run_id
            self.last_point = ev.point
        elif isinstance(ev, Progress):
            self.run_id = ev.run_id
            self.points_done, self.points_total = ev.points_done, ev.points_total
            self.eta_wall_s = None if ev.eta_s is None else ev.eta_s / self.time_scale
        elif isinstance(ev, Paused):
            self.job_state = "paused"
        elif isinstance(ev, Resumed):
            self.job_state = "running"
        elif isinstance(ev, RunStop):
            self.run_status, self.run_reason, self.points_done = ev.status, ev.reason, max(self.points_done, ev.points)
            self.job_state = {"ok": "done", "aborted": "cancelled"}.get(ev.status, ev.status)
            self.eta_wall_s = 0.0 if ev.status == "ok" else None

    def render(self) -> Any:
        from rich.console import Group
        from rich.progress_bar import ProgressBar
        from rich.table import Table
        from rich.text import Text

        def line(label: str, text: str, style: str = "") -> Text:
            t = Text()
            t.append(f"{label:<12}", style="bold")
            t.append(text, style=style)
            return t

        rows: list[Any] = [Text(f"axiscal watch — cell {self.cell} at {self.endpoint}", style="bold underline")]
        if self.run_id or self.job_id:
            state = self.job_state + (f" ({self.run_status}: {self.run_reason})" if self.run_status and self.run_reason else "")
            rows.append(line("Job", f"{self.job_id or '-'} {self.job_kind}  run {self.run_id or '-'}  {state}"))
        else:
            rows.append(line("Job", "no active job"))
        total = self.points_total or None
        eta = "-" if self.eta_wall_s is None else _duration(self.eta_wall_s)
        bar = Table.grid(padding=(0, 1))
        bar.add_row(Text(f"{'Progress':<11}", style="bold"), ProgressBar(total=total or 1, completed=self.points_done if total else 0, width=30),
                    f"{self.points_done}/{self.points_total} points", f"ETA {eta}")
        rows.append(bar)
        if not self.axes:
            rows.append(line("Axis", "no axis state yet"))
        for st in self.axes.values():
            flags = " ".join(n for n, on in (("enabled", st.enabled), ("homed", st.homed), ("moving", st.moving), ("in-position", st.in_position)) if on)
            faults = ("faults: " + ", ".join(st.faults)) if st.faults else "no faults"
            rows.append(line(f"Axis {st.axis}", f"position {st.position_mm:.4f} mm  {st.velocity_mm_s:.2f} mm/s  {flags or 'disabled'}  {faults}",
                             "red" if st.faults else ""))
        p = self.last_point
        if p is None:
            rows.append(line("Last point", "-"))
        else:
            arrow = "↑" if p.direction == "up" else "↓"
            rows.append(line("Last point", f"#{p.seq + 1} target {p.target_mm:.3f} mm run {p.run} {arrow}  deviation {p.deviation_um:+.3f} µm"
                             + ("" if p.stable else "  UNSTABLE")))
        e = self.env
        if e is None:
            rows.append(line("Environment", "-"))
        else:
            air = ", ".join(f"{t:.3f}" for t in e.air_temp_c) or "-"
            mat = ", ".join(f"{t:.3f}" for t in e.material_temp_c) or "-"
            rows.append(line("Environment", f"air {air} °C  {e.pressure_pa / 100:.2f} hPa  {e.humidity_pct:.1f} %RH  "
                             f"λ {e.wavelength_nm:.5f} nm  mat. {mat} °C"))
        rows.append(Text("Log", style="bold"))
        for r in self.log:
            style = {"warning": "yellow", "error": "red", "critical": "bold red"}.get(r.level, "")
            rows.append(Text(f"  {time.strftime('%H:%M:%S', time.localtime(r.time))} {r.level:<7} {r.source}: {r.message}", style=style))
        if not self.log:
            rows.append(Text("  -"))
        return Group(*rows)


def _duration(s: float) -> str:
    s = max(0, int(round(s)))
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@click.command(epilog="Exit status: 0 when it ends (Ctrl-C, --for, --once); 3 no daemon reachable.")
@click.option("--run", "run_id", default="*", metavar="RUN", help="Follow only this run's events (default: any).")
@click.option("--for", "for_s", type=click.FloatRange(min=0, min_open=True), default=None, metavar="SECONDS",
              help="Stop after this many seconds.")
@click.option("--once", is_flag=True, help="Collect for a second, print one frame, exit.")
@cell_options
def watch(run_id: str, for_s: float | None, once: bool, target: CellTarget) -> None:
    """Live view of the cell: progress bar, ETA, axis position, last point, environment, log tail."""
    run(_watch(run_id, 1.0 if once else for_s, once, target), interrupt_code=EXIT_OK)


async def _watch(run_filter: str, for_s: float | None, once: bool, target: CellTarget) -> int:
    from rich.console import Console
    from rich.live import Live

    from .show import job_kind

    async with target.connect() as cell:
        state = WatchState(cell=target.cell, endpoint=target.endpoint)
        subs = [cell.events(run_filter), cell.axis_state(maxlen=32), cell.environment(maxlen=8), cell.log(maxlen=LOG_TAIL)]
        await _join_active(cell, state, run_filter, job_kind)

        async def pump(sub, apply) -> None:
            async for msg in sub:
                apply(msg)

        pumps = [
            asyncio.ensure_future(pump(subs[0], state.on_event)),
            asyncio.ensure_future(pump(subs[1], lambda s: state.axes.__setitem__(s.axis, s))),
            asyncio.ensure_future(pump(subs[2], lambda e: setattr(state, "env", e))),
            asyncio.ensure_future(pump(subs[3], state.log.append)),
        ]
        import sys

        console = Console(highlight=False, width=None if sys.stdout.isatty() else 160)
        deadline = None if for_s is None else time.monotonic() + for_s
        try:
            if once:
                await _sleep_until(deadline)
                console.print(state.render())
                return EXIT_OK
            with Live(state.render(), console=console, refresh_per_second=REFRESH_HZ, transient=False) as live:
                while deadline is None or time.monotonic() < deadline:
                    await asyncio.sleep(1 / REFRESH_HZ if deadline is None else min(1 / REFRESH_HZ, max(0.0, deadline - time.monotonic())))
                    live.update(state.render())
                live.update(state.render())
        finally:
            for s in subs:
                s.close()
            for p in pumps:
                p.cancel()
            await asyncio.gather(*pumps, return_exceptions=True)
    return EXIT_OK


async def _sleep_until(deadline: float | None) -> None:
    if deadline is not None:
        await asyncio.sleep(max(0.0, deadline - time.monotonic()))


async def _join_active(cell, state: WatchState, run_filter: str, job_kind) -> None:
    """Start from what the daemon knows now: the active job's progress and last point."""
    jobs = await cell.jobs()
    active = [j for j in jobs if j.state in ("running", "paused") and (run_filter == "*" or j.run_id == run_filter)]
    if not active:
        return
    j = active[-1]
    state.job_id, state.job_kind, state.job_state, state.run_id = j.job_id, job_kind(j), j.state, j.run_id
    state.points_done, state.points_total = j.points_done, j.points_total
    if j.run_id:
        try:
            replay = await cell.points(j.run_id)
        except Exception:  # noqa: BLE001 - the view works without it
            return
        if replay.start is not None:
            state.time_scale = replay.start.time_scale or 1.0
        if replay.points:
            state.last_point = replay.points[-1]
