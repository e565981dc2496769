"""attocube IDS3010 over its JSON-RPC 2.0 interface (TCP 9090), as the vendor's public API uses it.

Wire facts taken from the vendor's MIT-licensed ``attocube-systems/IDS-APIs`` Python client:

* a request is one JSON object ``{"jsonrpc": "2.0", "method": ..., "params": [...], "id": n,
  "api": 2}`` written with no terminator (``params`` left out when empty); the device
  answers one JSON object per line (``\\r\\n``) and replies are matched by ``id``;
* every ``result`` is a list whose first element is the device's error number (0 = ok),
  followed by the values; ``com.attocube.system.errorNumberToString [language, n]`` turns
  a number into text; the numbers themselves are not published, so this driver never
  interprets them, it only asks the device what they mean;
* positions and displacements are in picometres (``getAxesDisplacement`` → ``[err, d0, d1, d2]``);
  signal quality (``getAxisSignalQuality [axis]`` → ``[err, contrast‰, baseline‰]``).

Sampling: the JSON-RPC interface answers one snapshot per request, so this driver polls
``getAxesDisplacement`` at ``sample_rate_hz`` (a target; each sample is stamped with the
clock time halfway between request and reply, so the real spacing shows in ``t``). The
IDS's separate high-rate streaming interface is not implemented here.

Environment: the IDS has no weather station of its own. With an attocube ECU attached
(``com.attocube.ecu.*``) readings come from it; otherwise :meth:`environment` returns
the last ECU reading, or the configured :class:`EnvDefaults`, and ``environment_source``
says which (a warning is logged when that changes).
"""

from __future__ import annotations

import asyncio
import codecs
import itertools
import json
import logging
from dataclasses import dataclass
from typing import Any, Literal

from axiscal.daemon.clock import Clock, WallClock
from axiscal.schemas import DeviceIdentity, EnvReading, SampleBatch
from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST, SIGNAL_INVALID, SIGNAL_OK

from .base import BatchReader, ConnectionLost, DeviceTimeout, DriverError

log = logging.getLogger(__name__)

DEFAULT_PORT = 9090
API_VERSION = 2
PM_PER_MM = 1e9

# Method names, spelled as in the vendor API.
IDS_SYSTEM = "com.attocube.ids.system"
IDS_DISPLACEMENT = "com.attocube.ids.displacement"
SYSTEM = "com.attocube.system"
ECU = "com.attocube.ecu"

GET_DEVICE_TYPE = f"{IDS_SYSTEM}.getDeviceType"
GET_CURRENT_MODE = f"{IDS_SYSTEM}.getCurrentMode"
START_MEASUREMENT = f"{IDS_SYSTEM}.startMeasurement"
STOP_MEASUREMENT = f"{IDS_SYSTEM}.stopMeasurement"
RESET_AXES = f"{IDS_SYSTEM}.resetAxes"
RESET_ERROR = f"{IDS_SYSTEM}.resetError"
GET_AXES_DISPLACEMENT = f"{IDS_DISPLACEMENT}.getAxesDisplacement"
GET_AXIS_SIGNAL_QUALITY = f"{IDS_DISPLACEMENT}.getAxisSignalQuality"
GET_SERIAL_NUMBER = f"{SYSTEM}.getSerialNumber"
GET_FIRMWARE_VERSION = f"{SYSTEM}.getFirmwareVersion"
ERROR_NUMBER_TO_STRING = f"{SYSTEM}.errorNumberToString"
ECU_ENABLE = f"{ECU}.enable"
ECU_GET_ENABLED = f"{ECU}.getEnabled"
ECU_GET_CONNECTED = f"{ECU}.getConnected"
ECU_GET_TEMPERATURE = f"{ECU}.getTemperatureInDegrees"
ECU_GET_PRESSURE = f"{ECU}.getPressureInHPa"
ECU_GET_HUMIDITY = f"{ECU}.getHumidityInPercent"
ECU_GET_REFRACTIVE_INDEX = f"{ECU}.getRefractiveIndex"

MODE_RUNNING = "measurement running"
MODE_STARTING = "measurement starting"
MODE_IDLE = "system idle"

#: errorNumberToString language: 0 gives the error's name, 1 a message for people.
_ERROR_TEXT_LANGUAGE = 1


class IdsError(DriverError):
    """The IDS refused a request: a JSON-RPC error object or a non-zero error number.

    ``code`` is the JSON-RPC error code (``rpc=True``) or the device's error number.
    """

    def __init__(self, message: str, *, method: str, code: int | None, rpc: bool):
        super().__init__(message)
        self.method = method
        self.code = code
        self.rpc = rpc


@dataclass(frozen=True, slots=True)
class EnvDefaults:
    """Environment to report when no ECU is attached: the operator's own measurement."""

    air_temp_c: float = 20.0
    pressure_pa: float = 101_325.0
    humidity_pct: float = 50.0


def refractive_index_of_air(temp_c: float, pressure_pa: float, humidity_pct: float) -> float:
    """NIST "shop-floor" approximation of the refractive index of air (good to ~1.5e-7).

    Used only where the device gives no index of its own (no ECU); the ECU's value wins.
    """
    return (
        1.0
        + 7.86e-4 * (pressure_pa / 1000.0) / (273.0 + temp_c)
        - 1.5e-11 * humidity_pct * (temp_c**2 + 160.0)
    )


class JsonRpcLink:
    """One TCP connection to the device, many requests in flight, replies matched by id.

    Why a reader task rather than read-after-write: the stream poller, the environment
    reader and the operator's commands share the link, and replies may come back in any
    order. A closed or reset connection fails every waiting request with ConnectionLost.
    """

    def __init__(self, host: str, port: int, timeout_s: float):
        self.host, self.port, self.timeout_s = host, port, timeout_s
        self._reader: asyncio.StreamReader | None = None
        self._writer: asyncio.StreamWriter | None = None
        self._task: asyncio.Task[None] | None = None
        self._pending: dict[int, asyncio.Future[dict[str, Any]]] = {}
        self._ids = itertools.count(1)
        self._lost: str | None = "not connected (call connect() first)"

    @property
    def address(self) -> str:
        return f"{self.host}:{self.port}"

    async def open(self) -> None:
        if self._writer is not None:
            await self.close()  # reconnecting: never leave the old socket behind
        try:
            self._reader, self._writer = await asyncio.wait_for(
                asyncio.open_connection(self.host, self.port), self.timeout_s
            )
        except TimeoutError:
            raise DeviceTimeout(
                f"attocube IDS at {self.address}: no TCP connection within {self.timeout_s:g} s"
            ) from None
        except OSError as exc:
            raise ConnectionLost(
                f"attocube IDS at {self.address}: cannot connect ({exc.strerror or exc}); "
                "check the device's IP address and that nothing else holds port "
                f"{self.port}"
            ) from None
        self._lost = None
        self._task = asyncio.create_task(self._read_loop(), name=f"ids-reader-{self.address}")

    async def close(self) -> None:
        self._fail_all(f"attocube IDS at {self.address}: connection closed by this driver")
        if self._writer is not None:
            self._writer.close()
            try:
                await self._writer.wait_closed()
            except (ConnectionError, OSError):
                pass
        if self._task is not None:
            self._task.cancel()
            try:
                await self._task
            except asyncio.CancelledError:
                pass
        self._writer = self._reader = self._task = None

    async def call(self, method: str, params: list[Any] | None = None,
                   timeout_s: float | None = None) -> list[Any]:
        """Send one request and return its ``result`` list; raises IdsError on an error object."""
        if self._lost is not None or self._writer is None:
            raise ConnectionLost(self._lost or f"attocube IDS at {self.address}: not connected")
        rid = next(self._ids)
        request: dict[str, Any] = {"jsonrpc": "2.0", "method": method, "id": rid, "api": API_VERSION}
        if params:
            request["params"] = params
        future: asyncio.Future[dict[str, Any]] = asyncio.get_running_loop().create_future()
        self._pending[rid] = future
        timeout = self.timeout_s if timeout_s is None else timeout_s
        try:
            self._writer.write(json.dumps(request).encode())
            await self._writer.drain()
            reply = await asyncio.wait_for(future, timeout)
        except TimeoutError:
            raise DeviceTimeout(
                f"attocube IDS at {self.address} did not answer {method} within {timeout:g} s"
            ) from None
        except (ConnectionError, OSError) as exc:
            self._fail_all(f"attocube IDS at {self.address}: connection lost while sending ({exc})")
            raise ConnectionLost(self._lost or str(exc)) from None
        finally:
            self._pending.pop(rid, None)
        return _result_of(reply, method)

    async def _read_loop(self) -> None:
        assert self._reader is not None
        decoder = codecs.getincrementaldecoder("utf-8")(errors="replace")
        parser = json.JSONDecoder()
        buffer = ""
        reason = f"attocube IDS at {self.address} closed the connection"
        try:
            while True:
                chunk = await self._reader.read(65536)
                if not chunk:
                    break
                buffer += decoder.decode(chunk)
                buffer = self._consume(buffer, parser)
        except (ConnectionError, OSError) as exc:
            reason = f"attocube IDS at {self.address}: connection reset ({exc})"
        self._fail_all(reason)

    def _consume(self, buffer: str, parser: json.JSONDecoder) -> str:
        """Dispatch every complete JSON object in ``buffer``; return the incomplete rest."""
        while True:
            text = buffer.lstrip()
            if not text:
                return ""
            try:
                message, end = parser.raw_decode(text)
            except json.JSONDecodeError:
                line, newline, rest = text.partition("\n")
                if not newline:
                    return text  # wait for the rest of the object
                log.warning("attocube IDS at %s sent a line that is not JSON: %.80r", self.address, line)
                buffer = rest
                continue
            buffer = text[end:]
            if isinstance(message, dict):
                future = self._pending.get(message.get("id"))  # type: ignore[arg-type]
                if future is not None and not future.done():
                    future.set_result(message)
                else:
                    log.debug("attocube IDS: reply nobody waits for (late after a timeout?): %.80r", message)

    def _fail_all(self, reason: str) -> None:
        if self._lost is None:
            self._lost = reason
        for future in self._pending.values():
            if not future.done():
                future.set_exception(ConnectionLost(reason))
        self._pending.clear()


def _result_of(reply: dict[str, Any], method: str) -> list[Any]:
    error = reply.get("error")
    if error is not None:
        if isinstance(error, dict):
            code = error.get("code")
            text = str(error.get("message", error))
        else:
            code, text = None, str(error)
        raise IdsError(
            f"attocube IDS rejected {method}: {text}" + (f" (JSON-RPC error {code})" if code is not None else ""),
            method=method, code=code, rpc=True,
        )
    result = reply.get("result")
    if not isinstance(result, list) or not result:
        raise DriverError(f"attocube IDS: malformed reply to {method}: {json.dumps(reply)[:120]}")
    return result


def _is_error_number(value: Any) -> bool:
    return value not in (0, None, "null")


class AttocubeInterferometer(BatchReader):
    """The :class:`~axiscal.daemon.drivers.base.Interferometer` for an attocube IDS3010.

    The three IDS axes are the three channels. ``timeout_s`` bounds every request (real
    seconds); ``sample_rate_hz`` is the polling target in clock time. Beam loss: a sample
    whose displacement came with a non-zero error number is ``SIGNAL_INVALID``; if, at the
    first such sample of a batch, an axis's contrast is below ``min_contrast_permille``, the
    batch's bad samples are also ``SIGNAL_BEAM_LOST``. The
    IDS keeps such an error until it is reset; :meth:`zero` resets it (a new reference is
    needed after a beam break anyway), :meth:`clear_error` does it alone.
    """

    def __init__(
        self,
        host: str,
        port: int = DEFAULT_PORT,
        timeout_s: float = 2.0,
        batch: int = 100,
        sample_rate_hz: float = 100.0,
        *,
        clock: Clock | None = None,
        start_timeout_s: float = 60.0,
        use_ecu: bool = True,
        env_defaults: EnvDefaults = EnvDefaults(),
        vacuum_wavelength_nm: float = 1530.0,
        min_contrast_permille: float = 100.0,
    ):
        if batch < 1:
            raise ValueError(f"batch must be at least 1, got {batch}")
        if not sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
        self.host, self.port = host, port
        self.batch = batch
        self.sample_rate_hz = float(sample_rate_hz)
        self.clock: Clock = clock or WallClock()
        self.start_timeout_s = start_timeout_s
        self.use_ecu = use_ecu
        self.env_defaults = env_defaults
        self.vacuum_wavelength_nm = vacuum_wavelength_nm
        self.min_contrast_permille = min_contrast_permille
        self.environment_source: Literal["ecu", "last-ecu", "configured"] = "configured"
        self._link = JsonRpcLink(host, port, timeout_s)
        self._closed = False
        self._seq = 0
        self._index = 0
        self._next_poll: float | None = None
        self._error_texts: dict[Any, str] = {}
        self._last_ecu: EnvReading | None = None
        self._source_reported = False

    # -- connection ---------------------------------------------------------------------

    async def connect(self) -> None:
        """Open the link and make sure a displacement measurement is running."""
        self._closed = False
        await self._link.open()
        mode = await self._value(GET_CURRENT_MODE)
        if mode != MODE_RUNNING:
            if mode != MODE_STARTING:
                log.info("attocube IDS at %s is in %r; starting the measurement", self._link.address, mode)
                await self._call(START_MEASUREMENT)
            await self._wait_for_mode(MODE_RUNNING)
        if self.use_ecu:
            try:
                await self._call(ECU_ENABLE)
            except IdsError as exc:
                log.warning("attocube IDS: cannot enable the ECU interface: %s", exc)

    async def close(self) -> None:
        self._closed = True
        await self._link.close()

    async def _wait_for_mode(self, wanted: str) -> None:
        deadline = self.clock.now() + self.start_timeout_s
        while True:
            mode = await self._value(GET_CURRENT_MODE)
            if mode == wanted:
                return
            if self.clock.now() > deadline:
                raise DeviceTimeout(
                    f"attocube IDS at {self._link.address} still in {mode!r} after "
                    f"{self.start_timeout_s:g} s; expected {wanted!r} (check the alignment and "
                    f"the system error: {IDS_SYSTEM}.getSystemError)"
                )
            await self.clock.sleep(0.05)

    # -- requests -----------------------------------------------------------------------

    async def _call(self, method: str, *params: Any, timeout_s: float | None = None) -> list[Any]:
        """A request whose non-zero error number is an error, explained in the device's words."""
        result = await self._link.call(method, list(params), timeout_s)
        if _is_error_number(result[0]):
            text = await self._error_text(result[0])
            short = method.rsplit(".", 1)[-1]
            raise IdsError(
                f"attocube IDS at {self._link.address}: {short} failed: {text} (error {result[0]})",
                method=method, code=result[0], rpc=False,
            )
        return result

    async def request(self, method: str, *params: Any, timeout_s: float | None = None) -> list[Any]:
        """Any vendor method by its full name; the ``result`` list (IdsError on a device error).

        ``timeout_s`` overrides the link's timeout for slow vendor calls.
        """
        return await self._call(method, *params, timeout_s=timeout_s)

    async def _value(self, method: str, *params: Any) -> Any:
        result = await self._call(method, *params)
        return result[1] if len(result) > 1 else None

    async def _error_text(self, number: Any) -> str:
        if number not in self._error_texts:
            try:
                result = await self._link.call(ERROR_NUMBER_TO_STRING, [_ERROR_TEXT_LANGUAGE, number])
                self._error_texts[number] = str(result[1]) if len(result) > 1 else f"error number {number}"
            except IdsError:
                return f"error number {number} (the device gave no text for it)"
        return self._error_texts[number]

    # -- Interferometer -----------------------------------------------------------------

    async def identity(self) -> DeviceIdentity:
        model = await self._value(GET_DEVICE_TYPE)
        serial = await self._value(GET_SERIAL_NUMBER)
        firmware = await self._value(GET_FIRMWARE_VERSION)
        return DeviceIdentity(
            role="interferometer", driver="attocube", model=str(model), serial=str(serial),
            firmware=str(firmware), address=self._link.address,
        )

    async def zero(self) -> None:
        """Clear a latched displacement error, then set all three axes to zero here."""
        await self.clear_error()
        await self._call(RESET_AXES)

    async def clear_error(self, renormalise: bool = False) -> None:
        """``resetError``: clear displacement errors; ``renormalise`` also re-fits the
        Lissajous figure, which the vendor documents as taking 14–20 s (hence the long timeout)."""
        await self._call(RESET_ERROR, renormalise, timeout_s=max(25.0, self._link.timeout_s) if renormalise else None)


    async def read(self, n: int = 1) -> SampleBatch:
        if n < 1:
            raise ValueError(f"n must be at least 1, got {n}")
        times: list[float] = []
        channels: tuple[list[float], list[float], list[float]] = ([], [], [])
        status: list[int] = []
        beam_lost: bool | None = None  # asked once per batch, at its first bad sample
        period = 1.0 / self.sample_rate_hz
        for _ in range(n):
            await self._wait_poll_slot(period)
            t_request = self.clock.now()
            result = await self._link.call(GET_AXES_DISPLACEMENT)
            t_reply = self.clock.now()
            if len(result) < 4:
                raise DriverError(f"attocube IDS: getAxesDisplacement returned {result!r}, expected 4 values")
            times.append(0.5 * (t_request + t_reply))
            for channel, pm in zip(channels, result[1:4]):
                channel.append(float(pm) / PM_PER_MM)
            if _is_error_number(result[0]):
                if beam_lost is None:
                    beam_lost = await self._beam_lost()
                status.append(SIGNAL_INVALID | (SIGNAL_BEAM_LOST if beam_lost else 0))
            else:
                status.append(SIGNAL_OK)
        first = self._index
        self._index += n
        self._seq += 1
        return SampleBatch(
            seq=self._seq, first_index=first, t=times,
            ch1_mm=channels[0], ch2_mm=channels[1], ch3_mm=channels[2], status=status,
        )

    async def _wait_poll_slot(self, period: float) -> None:
        now = self.clock.now()
        if self._next_poll is None or self._next_poll < now - period:
            self._next_poll = now  # first poll, or too far behind to catch up: restart the grid
        elif self._next_poll > now:
            await self.clock.sleep(self._next_poll - now)
        self._next_poll += period

    async def _beam_lost(self) -> bool:
        for axis in range(3):
            result = await self._link.call(GET_AXIS_SIGNAL_QUALITY, [axis])
            if len(result) > 1 and float(result[1]) < self.min_contrast_permille:
                return True
        return False

    async def signal_quality(self) -> list[tuple[float, float]]:
        """(contrast ‰, baseline ‰) of each axis, as the IDS reports them."""
        out = []
        for axis in range(3):
            result = await self._link.call(GET_AXIS_SIGNAL_QUALITY, [axis])
            out.append((float(result[1]), float(result[2])))
        return out

    async def environment(self) -> EnvReading:
        if self.use_ecu:
            reading = await self._ecu_reading()
            if reading is not None:
                self._set_source("ecu")
                self._last_ecu = reading
                return reading
        now = self.clock.now()
        if self._last_ecu is not None:
            self._set_source("last-ecu")
            return EnvReading(
                time=now, air_temp_c=list(self._last_ecu.air_temp_c), pressure_pa=self._last_ecu.pressure_pa,
                humidity_pct=self._last_ecu.humidity_pct, wavelength_nm=self._last_ecu.wavelength_nm,
            )
        self._set_source("configured")
        d = self.env_defaults
        n = refractive_index_of_air(d.air_temp_c, d.pressure_pa, d.humidity_pct)
        return EnvReading(
            time=now, air_temp_c=[d.air_temp_c], pressure_pa=d.pressure_pa, humidity_pct=d.humidity_pct,
            wavelength_nm=self.vacuum_wavelength_nm / n,
        )

    async def _ecu_reading(self) -> EnvReading | None:
        try:
            if not await self._value(ECU_GET_ENABLED) or not await self._value(ECU_GET_CONNECTED):
                return None
            temp_c = float(await self._value(ECU_GET_TEMPERATURE))
            pressure_pa = float(await self._value(ECU_GET_PRESSURE)) * 100.0
            humidity = float(await self._value(ECU_GET_HUMIDITY))
            index = float(await self._value(ECU_GET_REFRACTIVE_INDEX))
        except IdsError as exc:
            log.warning("attocube IDS: ECU reading failed: %s", exc)
            return None
        return EnvReading(
            time=self.clock.now(), air_temp_c=[temp_c], pressure_pa=pressure_pa, humidity_pct=humidity,
            wavelength_nm=self.vacuum_wavelength_nm / index,
        )

    def _set_source(self, source: Literal["ecu", "last-ecu", "configured"]) -> None:
        if source != self.environment_source or not self._source_reported:
            self._source_reported = True
            if source == "ecu":
                log.info("attocube IDS at %s: environment from the attached ECU", self._link.address)
            elif source == "last-ecu":
                log.warning("attocube IDS at %s: ECU not answering; reporting its last reading", self._link.address)
            else:
                log.warning(
                    "attocube IDS at %s: no ECU attached; environment is the configured values "
                    "(%s), not a measurement", self._link.address, self.env_defaults,
                )
        self.environment_source = source
