"""``axiscal sim ids``: a loopback attocube IDS3010 (JSON-RPC 2.0 over TCP) backed by the simulator.

On its own the emulator looks at a simulated axis nobody moves; ``--sweep-mm`` makes the
axis travel back and forth so a hand-held client sees the displacement change.
"""

from __future__ import annotations

import asyncio
import contextlib

import click

from .sim import serve_until_stopped


class _SweepingIds:
    """The emulator plus (optionally) a task that keeps the simulated axis moving."""

    def __init__(self, host: str, port: int, time_scale: float, seed: int, ecu: bool, sweep_mm: float):
        from axiscal.daemon.clock import ScaledClock
        from axiscal.daemon.sim.axis import SimAxis
        from axiscal.daemon.sim.environment import SimEnvironment
        from axiscal.daemon.sim.ids_emulator import IdsEmulator
        from axiscal.daemon.sim.interferometer import SimInterferometer

        self.clock = ScaledClock(time_scale)
        env = SimEnvironment(self.clock, seed=seed)
        self.axis = SimAxis(clock=self.clock, seed=seed, environment=env)
        ifm = SimInterferometer(self.axis, env, self.clock, seed=seed)
        self.emulator = IdsEmulator(host, port, clock=self.clock, interferometer=ifm, environment=env, ecu_connected=ecu)
        self.sweep_mm = sweep_mm
        self._task: asyncio.Task[None] | None = None

    @property
    def port(self) -> int:
        return self.emulator.port

    async def start(self) -> None:
        await self.emulator.start()
        if self.sweep_mm:
            self._task = asyncio.create_task(self._sweep())

    async def stop(self) -> None:
        if self._task is not None:
            self._task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._task
        await self.emulator.stop()

    async def _sweep(self) -> None:
        from axiscal.daemon.drivers.base import MotorStatus

        self.axis.enable()
        targets = (self.sweep_mm, 0.0)
        k = 0
        while True:
            self.axis.move_to(targets[k % 2])
            k += 1
            await self.clock.sleep(0.1)
            while MotorStatus.IN_POSITION not in self.axis.status():
                await self.clock.sleep(0.05)
            await self.clock.sleep(1.0)  # dwell at each end


@click.command("ids")
@click.option("--host", default="127.0.0.1", show_default=True, help="Address to listen on (loopback by default).")
@click.option("--port", type=click.IntRange(0, 65535), default=9090, show_default=True, help="TCP port (0 picks a free one).")
@click.option("--time-scale", type=click.FloatRange(min=0, min_open=True), default=1.0, show_default=True,
              help="Simulated seconds per real second.")
@click.option("--seed", type=int, default=0, show_default=True, help="Seed of the simulated axis, air and noise.")
@click.option("--ecu/--no-ecu", default=True, show_default=True,
              help="Whether an attocube ECU (weather station) is attached.")
@click.option("--sweep-mm", type=click.FloatRange(0.0, 200.0), default=0.0, show_default=True,
              help="Move the simulated axis between 0 and this position forever (0: it stays put).")
def ids(host: str, port: int, time_scale: float, seed: int, ecu: bool, sweep_mm: float) -> None:
    """attocube IDS3010: JSON-RPC 2.0 over TCP, positions in pm (getAxesDisplacement, resetAxes, ECU...)."""
    emulator = _SweepingIds(host, port, time_scale, seed, ecu, sweep_mm)
    extras = (", ECU" if ecu else ", no ECU") + (f", sweeping 0-{sweep_mm:g} mm" if sweep_mm else "")
    serve_until_stopped(emulator, host, port, f"attocube IDS3010 emulator (time x{time_scale:g}, seed {seed}{extras})")
