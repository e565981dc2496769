"""The emulator driven by hand: plain asyncio streams, no axiscal driver code on the client side."""

from __future__ import annotations

import asyncio

import pytest

MST_MOVING = 1 << 5
MST_IN_POSITION = 1 << 4


class PlainClient:
    """What an operator's terminal does: write ``text\\r``, read until the ``:`` prompt."""

    def __init__(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter):
        self.reader, self.writer = reader, writer

    @classmethod
    async def open(cls, port: int) -> PlainClient:
        return cls(*await asyncio.open_connection("127.0.0.1", port))

    async def send(self, text: str) -> str:
        self.writer.write(text.encode("ascii") + b"\r")
        await self.writer.drain()
        raw = await asyncio.wait_for(self.reader.readuntil(b":"), 5.0)
        return raw[:-1].decode("ascii").strip()

    async def close(self) -> None:
        self.writer.close()
        await self.writer.wait_closed()


async def test_enable_ptp_poll_mst_read_fpos(emulator) -> None:
    client = await PlainClient.open(emulator.port)
    try:
        assert await client.send("ENABLE 0") == ""
        assert await client.send("PTP 0, 10") == ""
        saw_moving = False
        for _ in range(2000):
            mst = int(await client.send("?MST(0)"))
            saw_moving |= bool(mst & MST_MOVING)
            if not mst & MST_MOVING and mst & MST_IN_POSITION:
                break
            await asyncio.sleep(0.002)
        else:
            pytest.fail("the move never ended")
        assert saw_moving
        fpos = float(await client.send("?FPOS(0)"))
        assert abs(fpos - 10.0) < emulator.axes[0].in_position_window
    finally:
        await client.close()


async def test_unknown_command_answers_error_number_and_text(emulator) -> None:
    client = await PlainClient.open(emulator.port)
    try:
        reply = await client.send("WIBBLE 3")
        assert reply.startswith("?")
        code = int(reply[1:])
        assert code == 1002
        assert await client.send(f"??{code}") == "Unrecognized command"
        # a known query with a bad index is a different error, also with a text
        reply = await client.send("?FPOS(9)")
        assert reply.startswith("?") and int(reply[1:]) != code
        assert await client.send(f"?{reply}") == "Index is out of range"
    finally:
        await client.close()


async def test_arrays_and_variables_by_hand(emulator) -> None:
    client = await PlainClient.open(emulator.port)
    try:
        assert await client.send("VEL(1)=33.5") == ""
        assert float(await client.send("?VEL(1)")) == 33.5
        assert emulator.axes[1].velocity == 33.5
        assert await client.send("SRLIMIT(1)=120") == ""
        assert float(await client.send("?SRLIMIT(1)")) == 120.0
        # a global array exists once a compiled buffer declares it
        for line in ("#3D", "#3A GLOBAL REAL TABLE(3)", "#3A TABLE(1)=2.5", "#3A STOP", "#3C", "START 3,1"):
            assert await client.send(line) == "", line
        for _ in range(200):
            if int(await client.send("?PST(3)")) & 2 == 0:
                break
            await asyncio.sleep(0.002)
        assert float(await client.send("?TABLE(1)")) == 2.5
        assert await client.send("TABLE(2)=-4") == ""
        assert float(await client.send("?TABLE(2)")) == -4.0
        assert (await client.send("?TABLE(7)")).startswith("?")
    finally:
        await client.close()


async def test_several_clients_at_once(emulator) -> None:
    clients = [await PlainClient.open(emulator.port) for _ in range(4)]
    try:
        await clients[0].send("ENABLE 0")
        await clients[1].send("PTP 0, 4")

        async def poll(c: PlainClient, n: int) -> list[str]:
            return [await c.send("?VR" if i % 2 else "?MST(0)") for i in range(n)]

        answers = await asyncio.gather(*(poll(c, 30) for c in clients))
        for per_client in answers:
            for i, value in enumerate(per_client):
                if i % 2:
                    assert "SPiiPlus" in value
                else:
                    assert int(value) & 1  # enabled: every client sees the same axis
    finally:
        for c in clients:
            await c.close()


async def test_lf_and_crlf_terminated_commands(emulator) -> None:
    reader, writer = await asyncio.open_connection("127.0.0.1", emulator.port)
    try:
        writer.write(b"?VR\r\n?SLLIMIT(0)\n")
        await writer.drain()
        first = await asyncio.wait_for(reader.readuntil(b":"), 5.0)
        second = await asyncio.wait_for(reader.readuntil(b":"), 5.0)
        assert b"SPiiPlus" in first
        assert float(second[:-1]) == emulator.axes[0].soft_limits[0]
    finally:
        writer.close()
