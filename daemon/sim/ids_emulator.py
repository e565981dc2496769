"""A loopback attocube IDS3010: the vendor's JSON-RPC 2.0 interface, backed by the simulator.

It speaks what the vendor's public client (``attocube-systems/IDS-APIs``) sends and expects:
one JSON object per request with no terminator (whitespace and newlines between requests
are tolerated), one JSON object plus ``\\r\\n`` per reply, results as ``[error number,
values...]``, positions in picometres. Method names are spelled out here on their own
(not imported from the driver) so a typo on either side shows up in the tests.

What is ours, not the vendor's: the error numbers in :data:`ERROR_TEXTS` (the real table is
not public; clients should only ever ask ``errorNumberToString`` for the text), the
timing of ``measurement starting``, and the ECU's refractive index (the simulated
environment's Edlén formula, evaluated at the ECU's own readings).

Device behaviour modelled: a displacement error (beam break, over-speed) is latched until
``resetError`` and reported as the error number of every ``getAxesDisplacement``; during
the break the IDS holds the last good value; the contrast of ``getAxisSignalQuality``
drops to a few ‰. Fault switches for tests: :meth:`drop`, :meth:`hang`, :meth:`slow`,
:meth:`beam_loss`.
Several clients may be connected; they share one device.
"""

from __future__ import annotations

import asyncio
import codecs
import json
import logging
import math
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

from axiscal.daemon.clock import Clock
from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST, SIGNAL_INVALID, SIGNAL_OVERSPEED

from .environment import refractive_index

log = logging.getLogger(__name__)

PM_PER_MM = 1e9

# Error numbers of this emulator (see module docstring).
ERR_NONE = 0
ERR_NOT_RUNNING = 1
ERR_BEAM_BREAK = 2
ERR_OVERSPEED = 3
ERR_SIGNAL = 4
ERR_BAD_AXIS = 5
ERR_ECU_DISABLED = 6
ERR_ECU_NOT_CONNECTED = 7
ERR_BUSY = 8

ERROR_TEXTS = {
    ERR_NONE: ("NO_ERROR", "No error"),
    ERR_NOT_RUNNING: ("MEASUREMENT_NOT_RUNNING", "The displacement measurement is not running"),
    ERR_BEAM_BREAK: ("DISPLACEMENT_ERROR_BEAM", "Displacement error: the beam was interrupted (contrast too low)"),
    ERR_OVERSPEED: ("DISPLACEMENT_ERROR_SPEED", "Displacement error: the target moved too fast"),
    ERR_SIGNAL: ("DISPLACEMENT_ERROR_SIGNAL", "Displacement error: the signal is invalid"),
    ERR_BAD_AXIS: ("INVALID_AXIS", "Invalid axis number; the IDS has axes 0, 1 and 2"),
    ERR_ECU_DISABLED: ("ECU_DISABLED", "The ECU interface is disabled; call com.attocube.ecu.enable"),
    ERR_ECU_NOT_CONNECTED: ("ECU_NOT_CONNECTED", "No ECU is connected"),
    ERR_BUSY: ("SYSTEM_BUSY", "The system is busy starting or stopping the measurement"),
}

MODE_IDLE = "system idle"
MODE_STARTING = "measurement starting"
MODE_RUNNING = "measurement running"

_RPC_PARSE_ERROR = -32700
_RPC_INVALID_REQUEST = -32600
_RPC_METHOD_NOT_FOUND = -32601
_RPC_INVALID_PARAMS = -32602

#: Longest stretch of simulated samples read at once; a client that polls rarely sees the
#: latest second (the simulator's samples are a function of time, so skipping is exact).
_MAX_WINDOW_S = 1.0


class DisplacementSource(Protocol):
    """What the emulator needs from the simulated interferometer."""

    def samples(self, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(t, ch1_mm, ch2_mm, ch3_mm, status) of the samples in [t0, t1)."""
        ...

    def interrupt_beam(self, duration_s: float) -> None: ...


class EnvironmentSource(Protocol):
    def reading(self, t: float | None = None) -> Any: ...


class _RpcError(Exception):
    def __init__(self, code: int, message: str):
        super().__init__(message)
        self.code, self.message = code, message


class _DeviceError(Exception):
    def __init__(self, number: int):
        super().__init__(ERROR_TEXTS[number][1])
        self.number = number


class IdsEmulator:
    """Serve an IDS3010 on ``host:port`` (``port=0`` picks a free one; see :attr:`port`)."""

    def __init__(
        self,
        host: str = "127.0.0.1",
        port: int = 9090,
        *,
        clock: Clock,
        interferometer: DisplacementSource,
        environment: EnvironmentSource | None = None,
        ecu_connected: bool = True,
        running: bool = False,
        start_delay_s: float = 2.0,
        device_type: str = "IDS3010",
        serial: str = "IDS-SIM-0001",
        firmware: str = "2.5.0-sim",
        working_distance_mm: tuple[float, float, float] = (50.0, 50.0, 50.0),
        contrast_permille: float = 850.0,
    ):
        self.host, self._port = host, port
        self.clock = clock
        self.interferometer = interferometer
        self.environment = environment
        self.ecu_connected = ecu_connected and environment is not None
        self.ecu_enabled = False
        self.start_delay_s = start_delay_s
        self.device_type, self.serial, self.firmware = device_type, serial, firmware
        self.working_distance_mm = working_distance_mm
        self.contrast_permille = contrast_permille
        self.device_name = "axiscal-ids-emulator"
        self.requests_served = 0
        self._server: asyncio.base_events.Server | None = None
        self._writers: set[asyncio.StreamWriter] = set()
        self._handlers: set[asyncio.Task[None]] = set()
        self._hang = False
        self._delay_s = 0.0
        now = clock.now()
        self._mode = MODE_RUNNING if running else MODE_IDLE
        self._running_at = now
        self._cursor = now
        self._raw_mm = [0.0, 0.0, 0.0]
        self._offset_mm = [0.0, 0.0, 0.0]
        self._status_now = 0
        self._latched = 0
        self._methods: dict[str, Callable[[list[Any]], list[Any]]] = self._method_table()

    # -- lifecycle ----------------------------------------------------------------------

    async def start(self) -> None:
        self._server = await asyncio.start_server(self._serve_client, self.host, self._port)
        self._port = self._server.sockets[0].getsockname()[1]
        log.info("IDS emulator listening on %s:%d", self.host, self._port)

    async def stop(self) -> None:
        if self._server is not None:
            self._server.close()
        self.drop()  # aborted transports end every handler on its own (no cancel: asyncio logs those)
        if self._handlers:
            await asyncio.wait(list(self._handlers), timeout=2.0)
        if self._server is not None:
            await self._server.wait_closed()
            self._server = None

    async def __aenter__(self) -> IdsEmulator:
        await self.start()
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.stop()

    async def serve_forever(self) -> None:
        if self._server is None:
            await self.start()
        assert self._server is not None
        await self._server.serve_forever()

    @property
    def port(self) -> int:
        return self._port

    @property
    def clients(self) -> int:
        return len(self._writers)

    # -- fault switches -----------------------------------------------------------------

    def drop(self) -> None:
        """Close every client connection at once (the server keeps listening)."""
        for writer in list(self._writers):
            transport = writer.transport
            transport.abort()
        self._writers.clear()

    def hang(self, on: bool = True) -> None:
        """Stop answering (requests are read and ignored) until ``hang(False)``."""
        self._hang = on

    def slow(self, delay_s: float) -> None:
        """Answer every request ``delay_s`` real seconds late (0: at once), in order."""
        self._delay_s = max(0.0, float(delay_s))

    def beam_loss(self, duration_s: float) -> None:
        """Interrupt the beam for ``duration_s`` simulated seconds from now."""
        self.interferometer.interrupt_beam(duration_s)

    # -- connection handling ------------------------------------------------------------

    async def _serve_client(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._writers.add(writer)
        task = asyncio.current_task()
        if task is not None:
            self._handlers.add(task)
        decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")
        parser = json.JSONDecoder()
        buffer = ""
        try:
            while True:
                chunk = await reader.read(65536)
                if not chunk:
                    break
                buffer += decoder.decode(chunk)
                while True:
                    text = buffer.lstrip()
                    if not text:
                        buffer = ""
                        break
                    try:
                        request, end = parser.raw_decode(text)
                    except json.JSONDecodeError:
                        line, newline, rest = text.partition("\n")
                        if not newline and len(text) < 1_000_000:
                            buffer = text
                            break  # incomplete object: wait for more
                        buffer = rest
                        self._send(writer, {"jsonrpc": "2.0", "id": None,
                                            "error": {"code": _RPC_PARSE_ERROR, "message": "Parse error"}})
                        continue
                    buffer = text[end:]
                    reply = self._handle(request)
                    if reply is not None and self._delay_s > 0:
                        asyncio.get_running_loop().call_later(self._delay_s, self._send, writer, reply)
                    elif reply is not None:
                        self._send(writer, reply)
                await writer.drain()
        except (ConnectionError, OSError):
            pass
        finally:
            self._writers.discard(writer)
            if task is not None:
                self._handlers.discard(task)
            writer.close()

    def _send(self, writer: asyncio.StreamWriter, reply: dict[str, Any]) -> None:
        if not writer.is_closing():
            writer.write(json.dumps(reply).encode() + b"\r\n")

    def _handle(self, request: Any) -> dict[str, Any] | None:
        if self._hang:
            return None
        if not isinstance(request, dict) or request.get("jsonrpc") != "2.0" or not isinstance(request.get("method"), str):
            rid = request.get("id") if isinstance(request, dict) else None
            return {"jsonrpc": "2.0", "id": rid,
                    "error": {"code": _RPC_INVALID_REQUEST, "message": "Invalid Request"}}
        rid = request.get("id")
        method = request["method"]
        params = request.get("params", [])
        try:
            if not isinstance(params, list):
                raise _RpcError(_RPC_INVALID_PARAMS, "Invalid params: params must be an array")
            handler = self._methods.get(method)
            if handler is None:
                raise _RpcError(_RPC_METHOD_NOT_FOUND, f"Method not found: {method}")
            result = handler(params)
        except _RpcError as exc:
            return {"jsonrpc": "2.0", "id": rid, "error": {"code": exc.code, "message": exc.message}}
        except _DeviceError as exc:
            result = [exc.number]
        self.requests_served += 1
        if "id" not in request:
            return None  # a notification
        return {"jsonrpc": "2.0", "id": rid, "result": result}

    # -- device state -------------------------------------------------------------------

    def _mode_now(self) -> str:
        if self._mode == MODE_STARTING and self.clock.now() >= self._running_at:
            self._mode = MODE_RUNNING
            self._cursor = self.clock.now()
        return self._mode

    def _refresh(self) -> None:
        """Read the simulator up to now: latest values, current and latched status."""
        now = self.clock.now()
        if now <= self._cursor:
            return
        t0 = max(self._cursor, now - _MAX_WINDOW_S)
        _t, ch1, ch2, ch3, status = self.interferometer.samples(t0, now)
        self._cursor = now
        if len(status) == 0:
            return
        status = np.asarray(status, dtype=np.int64)
        self._latched |= int(np.bitwise_or.reduce(status))
        self._status_now = int(status[-1])
        for axis, values in enumerate((ch1, ch2, ch3)):
            good = np.asarray(values, dtype=float)[status == 0]
            good = good[np.isfinite(good)]
            if len(good):
                self._raw_mm[axis] = float(good[-1])  # the IDS holds the last good value

    def _running(self) -> None:
        if self._mode_now() != MODE_RUNNING:
            raise _DeviceError(ERR_NOT_RUNNING)
        self._refresh()

    def _displacement_error(self) -> int:
        if self._latched & SIGNAL_BEAM_LOST:
            return ERR_BEAM_BREAK
        if self._latched & SIGNAL_OVERSPEED:
            return ERR_OVERSPEED
        if self._latched:
            return ERR_SIGNAL
        return ERR_NONE

    def _displacements_pm(self) -> list[int]:
        return [round((raw - off) * PM_PER_MM) for raw, off in zip(self._raw_mm, self._offset_mm)]

    def _absolute_pm(self) -> list[int]:
        return [round((wd + raw) * PM_PER_MM) for wd, raw in zip(self.working_distance_mm, self._raw_mm)]

    @staticmethod
    def _axis(params: list[Any], index: int = 0) -> int:
        if len(params) <= index:
            raise _RpcError(_RPC_INVALID_PARAMS, "Invalid params: missing axis")
        axis = params[index]
        if isinstance(axis, bool) or not isinstance(axis, int) or not 0 <= axis <= 2:
            raise _DeviceError(ERR_BAD_AXIS)
        return axis

    def _ecu_value(self, pick: Callable[[Any], float]) -> list[Any]:
        if not self.ecu_enabled:
            raise _DeviceError(ERR_ECU_DISABLED)
        if not self.ecu_connected or self.environment is None:
            raise _DeviceError(ERR_ECU_NOT_CONNECTED)
        return [ERR_NONE, float(pick(self.environment.reading(self.clock.now())))]

    # -- methods ------------------------------------------------------------------------

    def _method_table(self) -> dict[str, Callable[[list[Any]], list[Any]]]:
        ids_system = "com.attocube.ids.system."
        displacement = "com.attocube.ids.displacement."
        system = "com.attocube.system."
        ecu = "com.attocube.ecu."
        return {
            ids_system + "getDeviceType": lambda p: [ERR_NONE, self.device_type],
            ids_system + "getCurrentMode": lambda p: [ERR_NONE, self._mode_now()],
            ids_system + "startMeasurement": self._start_measurement,
            ids_system + "stopMeasurement": self._stop_measurement,
            ids_system + "resetAxes": self._reset_axes,
            ids_system + "resetAxis": self._reset_axis,
            ids_system + "resetError": self._reset_error,
            ids_system + "getSystemError": lambda p: [ERR_NONE, self._displacement_error()],
            ids_system + "getInitMode": lambda p: [ERR_NONE, 0],
            displacement + "getAxesDisplacement": self._get_axes_displacement,
            displacement + "getAxisDisplacement": self._get_axis_displacement,
            displacement + "getAbsolutePositions": self._get_absolute_positions,
            displacement + "getAbsolutePosition": self._get_absolute_position,
            displacement + "getReferencePositions": self._get_reference_positions,
            displacement + "getAxisSignalQuality": self._get_signal_quality,
            displacement + "getSignalQuality": self._get_signal_quality,
            displacement + "getMeasurementEnabled": lambda p: [ERR_NONE, self._mode_now() == MODE_RUNNING],
            system + "getSerialNumber": lambda p: [ERR_NONE, self.serial],
            system + "getFirmwareVersion": lambda p: [ERR_NONE, self.firmware],
            system + "getDeviceName": lambda p: [ERR_NONE, self.device_name],
            system + "errorNumberToString": self._error_number_to_string,
            ecu + "enable": self._ecu_enable,
            ecu + "disable": self._ecu_disable,
            ecu + "getEnabled": lambda p: [ERR_NONE, self.ecu_enabled],
            ecu + "getConnected": self._ecu_get_connected,
            ecu + "getTemperatureInDegrees": lambda p: self._ecu_value(lambda r: float(np.mean(r.air_temp_c))),
            ecu + "getPressureInHPa": lambda p: self._ecu_value(lambda r: r.pressure_pa / 100.0),
            ecu + "getHumidityInPercent": lambda p: self._ecu_value(lambda r: r.humidity_pct),
            ecu + "getRefractiveIndex": lambda p: self._ecu_value(
                lambda r: float(refractive_index(float(np.mean(r.air_temp_c)), r.pressure_pa, r.humidity_pct))),
        }

    def _start_measurement(self, params: list[Any]) -> list[Any]:
        mode = self._mode_now()
        if mode == MODE_IDLE:
            self._mode = MODE_STARTING
            self._running_at = self.clock.now() + self.start_delay_s
            self._latched = 0
            self._mode_now()  # start_delay_s == 0 runs at once
        elif mode == MODE_STARTING:
            raise _DeviceError(ERR_BUSY)
        return [ERR_NONE]

    def _stop_measurement(self, params: list[Any]) -> list[Any]:
        if self._mode_now() == MODE_STARTING:
            raise _DeviceError(ERR_BUSY)
        self._mode = MODE_IDLE
        return [ERR_NONE]

    def _reset_axes(self, params: list[Any]) -> list[Any]:
        self._running()
        self._offset_mm = list(self._raw_mm)
        return [ERR_NONE]

    def _reset_axis(self, params: list[Any]) -> list[Any]:
        axis = self._axis(params)
        self._running()
        self._offset_mm[axis] = self._raw_mm[axis]
        return [ERR_NONE]

    def _reset_error(self, params: list[Any]) -> list[Any]:
        if len(params) != 1 or not isinstance(params[0], bool):
            raise _RpcError(_RPC_INVALID_PARAMS, "Invalid params: resetError takes one boolean")
        self._running()
        self._latched = self._status_now  # still broken now? then it stays broken
        return [ERR_NONE]

    def _get_axes_displacement(self, params: list[Any]) -> list[Any]:
        self._running()
        return [self._displacement_error(), *self._displacements_pm()]

    def _get_axis_displacement(self, params: list[Any]) -> list[Any]:
        axis = self._axis(params)
        self._running()
        return [self._displacement_error(), self._displacements_pm()[axis]]

    def _get_absolute_positions(self, params: list[Any]) -> list[Any]:
        self._running()
        return [self._displacement_error(), *self._absolute_pm()]

    def _get_absolute_position(self, params: list[Any]) -> list[Any]:
        axis = self._axis(params)
        self._running()
        return [self._displacement_error(), self._absolute_pm()[axis]]

    def _get_reference_positions(self, params: list[Any]) -> list[Any]:
        self._running()
        refs = [round((wd + off) * PM_PER_MM) for wd, off in zip(self.working_distance_mm, self._offset_mm)]
        return [self._displacement_error(), *refs]

    def _get_signal_quality(self, params: list[Any]) -> list[Any]:
        axis = self._axis(params)
        self._running()
        if self._status_now & (SIGNAL_BEAM_LOST | SIGNAL_INVALID):
            return [self._displacement_error(), 3, 1]
        # a slow, axis-dependent wobble so the value looks measured, not constant
        wobble = 15.0 * math.sin(self.clock.now() / 7.0 + axis)
        return [self._displacement_error(), round(self.contrast_permille - 10 * axis + wobble), 12]

    def _error_number_to_string(self, params: list[Any]) -> list[Any]:
        if len(params) != 2 or not all(isinstance(p, int) for p in params):
            raise _RpcError(_RPC_INVALID_PARAMS, "Invalid params: errorNumberToString takes [language, number]")
        language, number = params
        name, text = ERROR_TEXTS.get(number, (f"UNKNOWN_{number}", f"Unknown error number {number}"))
        return [ERR_NONE, name if language == 0 else text]

    def _ecu_enable(self, params: list[Any]) -> list[Any]:
        self.ecu_enabled = True
        return [ERR_NONE]

    def _ecu_disable(self, params: list[Any]) -> list[Any]:
        self.ecu_enabled = False
        return [ERR_NONE]

    def _ecu_get_connected(self, params: list[Any]) -> list[Any]:
        if not self.ecu_enabled:
            raise _DeviceError(ERR_ECU_DISABLED)
        return [ERR_NONE, self.ecu_connected]
