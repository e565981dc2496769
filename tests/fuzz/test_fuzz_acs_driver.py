"""The ACS driver against a scripted, misbehaving controller: garbage, partial replies, slow
bytes, random disconnects and silence.

Every driver call must end, within a bound derived from its timeout, in a value or a
:class:`DriverError` (subclass) — never a hang, never another exception type. The
script is drawn by hypothesis (derandomised): for each command line the server
receives it takes the next action of the script.
"""

from __future__ import annotations

import asyncio

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from axiscal.daemon.drivers.acs import AcsMotionController
from axiscal.daemon.drivers.base import DriverError

TIMEOUT_S = 0.05  # per exchange
PLAUSIBLE = [b"0\r:", b"1.5\r:", b"17\r:", b":", b"?1002\r:", b"?3102\r:", b"axiscal v1\r:", b"  16.0 \n:", b"?", b"1e400\r:",
             b"nan\r:", b"inf\r:", b"garbage\r:", b"1.2.3\r:", b"0x1F\r:", b"-\r:", b"\xff\xfe\r:", b"12 34\r:", b"\r\n:\r\n:", b"?99999999999999999999\r:"]

action = st.one_of(
    st.tuples(st.just("reply"), st.sampled_from(PLAUSIBLE)),
    st.tuples(st.just("reply"), st.binary(max_size=40)),
    st.tuples(st.just("slow"), st.sampled_from(PLAUSIBLE), st.floats(0.001, 0.03)),
    st.tuples(st.just("partial"), st.sampled_from([b"1.2", b"?10", b"0\r", b"?1002"])),
    st.just(("close",)),
    st.just(("silence",)),
)


class ScriptedController:
    """A TCP server that answers each command line with the script's next action (then valid prompts)."""

    def __init__(self, script: list[tuple]):
        self.script = list(script)
        self.server: asyncio.base_events.Server | None = None

    async def start(self) -> int:
        self.server = await asyncio.start_server(self._serve, "127.0.0.1", 0)
        return self.server.sockets[0].getsockname()[1]

    async def stop(self) -> None:
        assert self.server is not None
        self.server.close()
        await asyncio.wait_for(self.server.wait_closed(), 2)

    async def _serve(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        pending = b""
        try:
            while True:
                data = await reader.read(1024)
                if not data:
                    return
                pending += data
                while b"\r" in pending:
                    _, pending = pending.split(b"\r", 1)
                    act = self.script.pop(0) if self.script else ("reply", b"0\r:")
                    if act[0] == "reply":
                        writer.write(act[1])
                    elif act[0] == "slow":
                        for b in act[1]:
                            writer.write(bytes([b]))
                            await writer.drain()
                            await asyncio.sleep(act[2])
                    elif act[0] == "partial":
                        writer.write(act[1])
                    elif act[0] == "close":
                        writer.transport.abort()
                        return
                    await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            writer.close()


CALLS = [
    ("connect", lambda d: d.connect(), 4),
    ("state", lambda d: d.state(), 12),
    ("soft_limits", lambda d: d.soft_limits(), 6),
    ("enable", lambda d: d.enable(), 4),
    ("move_absolute", lambda d: d.move_absolute(12.5), 8),
    ("wait_in_position", lambda d: d.wait_in_position(0.2), 60),
    ("halt", lambda d: d.halt(), 4),
    ("identity", lambda d: d.identity(), 4),
]


async def _scenario(script: list[tuple], order: list[int]) -> list[str]:
    server = ScriptedController(script)
    port = await server.start()
    drv = AcsMotionController("127.0.0.1", port, timeout_s=TIMEOUT_S, poll_interval_s=0.005, error_prompt_grace_s=0.01)
    outcomes = []
    try:
        for i in order:
            name, call, exchanges = CALLS[i]
            bound = exchanges * (TIMEOUT_S + 0.04) + 0.5  # every exchange may run into its timeout (slow bytes count too)
            try:
                await asyncio.wait_for(call(drv), bound)
                outcomes.append(f"{name}: value")
            except asyncio.TimeoutError:
                raise AssertionError(f"{name} hung (> {bound:.2f} s)") from None
            except DriverError as exc:
                outcomes.append(f"{name}: {type(exc).__name__}")
                if "not connected" in str(exc) or "lost" in str(exc).lower():
                    try:
                        await asyncio.wait_for(drv.connect(), 1.0)
                    except DriverError:
                        pass
    finally:
        await drv.close()
        await server.stop()
    return outcomes


@settings(max_examples=120, derandomize=True, database=None, deadline=None, suppress_health_check=list(HealthCheck))
@given(script=st.lists(action, min_size=1, max_size=30), order=st.lists(st.integers(0, len(CALLS) - 1), min_size=1, max_size=8))
@example(script=[("reply", b"v1\r:"), ("reply", b"garbage\r:")], order=[1])  # FPOS not a number
@example(script=[("reply", b"v1\r:"), ("reply", b"1\r:"), ("reply", b"2\r:"), ("reply", b"nan\r:")], order=[1])  # MST nan
@example(script=[("reply", b"v1\r:"), ("reply", b"1\r:"), ("reply", b"2\r:"), ("reply", b"inf\r:")], order=[1])  # MST inf
@example(script=[("reply", b"v1\r:"), ("reply", b"-\r:")], order=[2])  # SLLIMIT '-'
def test_driver_survives_a_misbehaving_controller(script, order):
    outcomes = asyncio.run(_scenario(script, [0, *order]))
    assert len(outcomes) == len(order) + 1
