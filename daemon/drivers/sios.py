"""SIOS interferometers (SP 2000 TR, the seed's device) through the vendor library ``siosifm``.

SIOS publishes no wire protocol; the device is driven through its C library, loaded here
with ctypes from the path the cell config names. Every vendor call blocks, so each runs
in a worker thread (``asyncio.to_thread``), one at a time (the library is not documented
as thread-safe); draining a batch of samples is a single trip to the thread.

ASSUMPTIONS — everything this module believes about the library, in one place
(:data:`SIGNATURES` and the ``IFM_*`` constants below). They come from public ctypes/C#/C
wrappers and examples of ``siosifm`` (not from SIOS's own manual, which is not public):

* ``int IfmInit(void)`` and ``int IfmStart/IfmSetToZero/IfmSetMeasurement(...)``: a
  negative return is an error number (``IFM_ERROR_*``), 0 or positive is success;
* ``int IfmOpenUSB(int id)``, ``int IfmOpenCOM(int port)``, ``int IfmOpenNetwork(char *host)``
  return the device number, negative on error;
* ``int IfmSetMeasurement(int dev, unsigned flags, double outputWordRate)``;
* ``int IfmSetToZero(int dev, int channelMask)`` also clears the beam-break/overflow flags;
* ``int IfmValueCount(int dev)`` samples waiting; ``int IfmGetValues(int dev)`` moves the
  oldest into the DLL's "current" slot; ``double IfmLengthValue(int dev, int ch)`` reads it,
  in **nanometres**;
* ``double IfmTemperature(int dev, int ch)`` in °C, ``double IfmAirPressure(int dev, int ch)``
  in Pa, ``double IfmHumidity(int dev, int ch)`` in %, ``double IfmWavelength(int dev, int ch)``
  in nm (corrected, in air);
* ``unsigned IfmStatus(int dev, int ch)`` flags as in :data:`IFM_STATUS_*`, sticky until
  ``IfmSetToZero``;
* the device sends at the output word rate it reports (``IfmDeviceInfo(dev, 2)``), so a
  sample's time is the start time plus its index over that rate (the library gives no
  timestamps).

Tests drive this module through a labelled fake of the library at the Python boundary
(``tests/ifm/fake_siosifm.py``); nothing here has run against a real SIOS device.
"""

from __future__ import annotations

import asyncio
import ctypes
import logging
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from axiscal.daemon.clock import Clock, WallClock
from axiscal.schemas import DeviceIdentity, EnvReading, SampleBatch
from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST, SIGNAL_INVALID, SIGNAL_OK

from .base import BatchReader, ConnectionLost, DeviceTimeout, DriverError

log = logging.getLogger(__name__)

T = TypeVar("T")

NM_PER_MM = 1e6
CHANNELS = 3

# -- constants of the vendor header (siosifmdef.h, as public wrappers spell it) -----------
IFM_MEAS_THREECHANNEL = 0x0700
IFM_MEAS_LENGTH = 0x0002
IFM_CHANNEL1, IFM_CHANNEL2, IFM_CHANNEL3 = 0x01, 0x02, 0x04
IFM_STATUS_BEAMBREAK_QUADRANT = 0x0001
IFM_STATUS_BEAMBREAK_LEVEL = 0x0002
IFM_STATUS_LASER_WAS_UNSTABLE = 0x0020
IFM_STATUS_BUFFER_OVERFLOW_DEV = 0x0100
IFM_STATUS_BUFFER_OVERFLOW_DLL = 0x0200
IFM_STATUS_BAD_REQUEST = 0x8000
IFM_DEVINFO_OUTRATE = 2
IFM_DEVINFO_SERIALNUMBER = 9
IFM_DEVINFO_READY = 11
IFM_ENVIR_SENSORMASK = 0x0070
IFM_ENVIR_SENSOR_TEMP_MATERIAL = 0x40
IFM_ENVIR_VALID = 0x0100

IFM_ERRORS = {
    -1: "device invalid", -2: "bad channel", -3: "bad device type", -4: "data length",
    -6: "unknown error", -10: "too many devices", -11: "bad request type", -12: "invalid USB id",
    -13: "cannot create handle", -15: "I2C in use", -16: "I2C write", -17: "I2C timeout",
    -18: "output word rate too high", -19: "information not available", -20: "bad sensor",
    -21: "I2C read", -22: "bad parameter", -23: "SPI answer", -100: "not implemented",
}

_int, _uint, _double, _char_p = ctypes.c_int, ctypes.c_uint, ctypes.c_double, ctypes.c_char_p

#: name → (argtypes, restype, required). Open functions are required only for their connection.
SIGNATURES: dict[str, tuple[list[Any], Any, bool]] = {
    "IfmInit": ([], _int, True),
    "IfmOpenUSB": ([_int], _int, False),
    "IfmOpenCOM": ([_int], _int, False),
    "IfmOpenNetwork": ([_char_p], _int, False),
    "IfmSetMeasurement": ([_int, _uint, _double], _int, True),
    "IfmSetToZero": ([_int, _int], _int, True),
    "IfmStart": ([_int], _int, True),
    "IfmValueCount": ([_int], _int, True),
    "IfmGetValues": ([_int], _int, True),
    "IfmLengthValue": ([_int, _int], _double, True),
    "IfmTemperature": ([_int, _int], _double, True),
    "IfmAirPressure": ([_int, _int], _double, True),
    "IfmStatus": ([_int, _int], _uint, True),
    # optional: used when present
    "IfmHumidity": ([_int, _int], _double, False),
    "IfmWavelength": ([_int, _int], _double, False),
    "IfmStop": ([_int], _int, False),
    "IfmCloseDevice": ([_int], None, False),
    "IfmClose": ([], None, False),
    "IfmGetErrorString": ([_int], _char_p, False),
    "IfmDeviceInfo": ([_int, _int], _int, False),
    "IfmFirmwareVersion": ([_int], _int, False),
    "IfmDLLVersionString": ([], _char_p, False),
    "IfmEnvSensorCount": ([_int], _int, False),
    "IfmSensorProperty": ([_int, _int], _uint, False),
    "IfmSensorValue": ([_int, _int], _double, False),
}

_OPEN_FUNCTION = {"usb": "IfmOpenUSB", "com": "IfmOpenCOM", "network": "IfmOpenNetwork"}


class SiosConfigError(DriverError):
    """The SIOS library or connection is not configured right (nothing was sent to a device)."""


def parse_connection(connection: str) -> tuple[str, Any]:
    """``usb`` / ``usb:N`` / ``com:PORT`` / ``network:HOST`` → (kind, argument of the open call)."""
    kind, _, arg = connection.strip().partition(":")
    kind = kind.lower()
    try:
        if kind == "usb":
            return kind, int(arg) if arg else 0
        if kind == "com" and arg:
            port = arg.upper().removeprefix("COM")
            return kind, int(port)
        if kind == "network" and arg:
            return kind, arg.encode()
    except ValueError:
        pass
    raise SiosConfigError(
        f"SIOS connection {connection!r} not understood: use 'usb', 'usb:N', 'com:PORT' "
        "(e.g. com:3) or 'network:HOST'"
    )


def load_library(library_path: str | os.PathLike[str]) -> ctypes.CDLL:
    path = Path(library_path)
    if not path.is_file():
        raise SiosConfigError(
            f"SIOS library not found at {str(path)!r}: install the SIOS 'siosifm' library "
            "(siosifm.dll / libsiosifm.so) and set the interferometer's library_path in the "
            "cell config to the file"
        )
    try:
        return ctypes.CDLL(str(path))
    except OSError as exc:
        raise SiosConfigError(
            f"cannot load the SIOS library {str(path)!r}: {exc} (not a shared library for this "
            "machine, or one of its dependencies is missing)"
        ) from None


class SiosLibrary:
    """The bound vendor functions: checks they all exist and declares their C signatures."""

    def __init__(self, lib: Any, label: str, open_function: str):
        self.label = label
        self._fns: dict[str, Callable[..., Any]] = {}
        missing = []
        declare = isinstance(lib, ctypes.CDLL)
        for name, (argtypes, restype, required) in SIGNATURES.items():
            try:
                fn = getattr(lib, name)
            except AttributeError:
                if required or name == open_function:
                    missing.append(name)
                continue
            if declare:
                fn.argtypes = argtypes
                fn.restype = restype
            self._fns[name] = fn
        if missing:
            raise SiosConfigError(
                f"the SIOS library at {label!r} lacks {', '.join(missing)}: it is not the "
                "siosifm library, or a version without these functions; set library_path to "
                "a siosifm build that has them"
            )

    def has(self, name: str) -> bool:
        return name in self._fns

    def __getattr__(self, name: str) -> Callable[..., Any]:
        try:
            return self.__dict__["_fns"][name]
        except KeyError:
            raise AttributeError(name) from None

    def error_text(self, code: int) -> str:
        if self.has("IfmGetErrorString"):
            try:
                text = self._fns["IfmGetErrorString"](code)
                if text:
                    return text.decode(errors="replace") if isinstance(text, bytes) else str(text)
            except Exception:  # noqa: BLE001 - a failing error lookup must not hide the error
                pass
        return IFM_ERRORS.get(code, f"error {code}")


def _status_word(flags: int) -> int:
    word = SIGNAL_OK
    if flags & (IFM_STATUS_BEAMBREAK_QUADRANT | IFM_STATUS_BEAMBREAK_LEVEL):
        word |= SIGNAL_BEAM_LOST | SIGNAL_INVALID
    if flags & (IFM_STATUS_BAD_REQUEST | IFM_STATUS_LASER_WAS_UNSTABLE
                | IFM_STATUS_BUFFER_OVERFLOW_DEV | IFM_STATUS_BUFFER_OVERFLOW_DLL):
        word |= SIGNAL_INVALID
    return word


class SiosInterferometer(BatchReader):
    """The :class:`~axiscal.daemon.drivers.base.Interferometer` for a SIOS device via ``siosifm``.

    ``connection`` is ``usb`` / ``usb:N`` / ``com:PORT`` / ``network:HOST``, or the kind alone
    with ``address`` holding the rest (as the cell config spells it). ``library`` replaces the
    loaded CDLL (tests pass a labelled fake); ``library_path`` is
    then only used in messages. Humidity and wavelength come from the library when it has
    ``IfmHumidity`` / ``IfmWavelength``, else from ``humidity_pct`` and the vacuum
    wavelength; material temperatures from its material-temperature sensors, if any.
    """

    def __init__(
        self,
        library_path: str | os.PathLike[str],
        connection: str = "usb",
        sample_rate_hz: float = 1000.0,
        batch: int = 100,
        *,
        address: str = "",
        clock: Clock | None = None,
        library: Any = None,
        poll_interval_s: float = 0.01,
        ready_timeout_s: float = 10.0,
        model: str = "SIOS SP 2000 TR",
        humidity_pct: float = 50.0,
        vacuum_wavelength_nm: float = 632.99,
    ):
        if batch < 1:
            raise ValueError(f"batch must be at least 1, got {batch}")
        if not sample_rate_hz > 0:
            raise ValueError(f"sample_rate_hz must be positive, got {sample_rate_hz}")
        self.library_path = str(library_path)
        if address and ":" not in connection:
            connection = f"{connection}:{address}"  # the cell config's (connection, address) pair
        self.connection = connection
        self._kind, self._open_arg = parse_connection(connection)
        self.sample_rate_hz = float(sample_rate_hz)
        self.batch = batch
        self.clock: Clock = clock or WallClock()
        self.poll_interval_s = poll_interval_s
        self.ready_timeout_s = ready_timeout_s
        self.model = model
        self.humidity_pct = humidity_pct
        self.vacuum_wavelength_nm = vacuum_wavelength_nm
        self._injected = library
        self._lib: SiosLibrary | None = None
        self._dev: int | None = None
        self._lock = asyncio.Lock()
        self._closed = True
        self._t_start = 0.0
        self._index = 0
        self._seq = 0

    # -- plumbing -----------------------------------------------------------------------

    async def _run(self, fn: Callable[..., T], *args: Any) -> T:
        """Run a blocking vendor call (or a sequence of them) off the event loop, one at a time."""
        async with self._lock:
            return await asyncio.to_thread(fn, *args)

    def _require(self) -> tuple[SiosLibrary, int]:
        if self._lib is None or self._dev is None or self._closed:
            raise ConnectionLost(f"SIOS interferometer on {self.connection}: not connected (call connect() first)")
        return self._lib, self._dev

    def _check(self, lib: SiosLibrary, what: str, rc: int) -> int:
        if rc < 0:
            raise DriverError(f"SIOS interferometer on {self.connection}: {what} failed: {lib.error_text(rc)} ({rc})")
        return rc

    # -- connection ---------------------------------------------------------------------

    async def connect(self) -> None:
        open_function = _OPEN_FUNCTION[self._kind]
        raw = self._injected if self._injected is not None else load_library(self.library_path)
        lib = SiosLibrary(raw, self.library_path, open_function)
        self._lib = lib
        dev = await self._run(self._open_blocking, lib, open_function)
        try:
            if lib.has("IfmDeviceInfo"):
                await self._wait_ready(lib, dev)
                rate = await self._run(lib.IfmDeviceInfo, dev, IFM_DEVINFO_OUTRATE)
                if rate > 0 and rate != self.sample_rate_hz:
                    log.info("SIOS: device runs at %s Hz (asked for %s Hz)", rate, self.sample_rate_hz)
                    self.sample_rate_hz = float(rate)
            self._check(lib, "IfmStart", await self._run(lib.IfmStart, dev))
        except BaseException:
            await self._run(self._shutdown_blocking, lib, dev)
            raise
        self._dev = dev
        self._closed = False
        self._t_start = self.clock.now()
        self._index = 0

    def _open_blocking(self, lib: SiosLibrary, open_function: str) -> int:
        self._check(lib, "IfmInit", lib.IfmInit())
        dev: int | None = None
        try:
            opened = getattr(lib, open_function)(self._open_arg)
            if opened < 0:
                raise DriverError(
                    f"SIOS: cannot open the interferometer on {self.connection} ({open_function}): "
                    f"{lib.error_text(opened)} ({opened}); check the cable or address and that no "
                    "other program holds the device"
                )
            dev = opened
            flags = IFM_MEAS_THREECHANNEL | IFM_MEAS_LENGTH
            self._check(lib, "IfmSetMeasurement", lib.IfmSetMeasurement(dev, flags, self.sample_rate_hz))
        except BaseException:
            self._shutdown_blocking(lib, dev)
            raise
        return dev

    async def _wait_ready(self, lib: SiosLibrary, dev: int) -> None:
        deadline = self.clock.now() + self.ready_timeout_s
        while not await self._run(lib.IfmDeviceInfo, dev, IFM_DEVINFO_READY):
            if self.clock.now() > deadline:
                raise DeviceTimeout(
                    f"SIOS interferometer on {self.connection} not ready for IfmStart after "
                    f"{self.ready_timeout_s:g} s"
                )
            await self.clock.sleep(self.poll_interval_s)

    async def close(self) -> None:
        if self._lib is None or self._closed:
            self._closed = True
            return
        self._closed = True
        await self._run(self._shutdown_blocking, self._lib, self._dev)
        self._dev = None

    @staticmethod
    def _shutdown_blocking(lib: SiosLibrary, dev: int | None) -> None:
        if dev is not None and lib.has("IfmStop"):
            lib.IfmStop(dev)
        if dev is not None and lib.has("IfmCloseDevice"):
            lib.IfmCloseDevice(dev)
        if lib.has("IfmClose"):
            lib.IfmClose()

    # -- Interferometer -----------------------------------------------------------------

    async def identity(self) -> DeviceIdentity:
        lib, dev = self._require()

        def ask() -> tuple[str, str]:
            serial = str(lib.IfmDeviceInfo(dev, IFM_DEVINFO_SERIALNUMBER)) if lib.has("IfmDeviceInfo") else ""
            parts = []
            if lib.has("IfmFirmwareVersion"):
                parts.append(f"firmware {lib.IfmFirmwareVersion(dev)}")
            if lib.has("IfmDLLVersionString"):
                dll = lib.IfmDLLVersionString()
                parts.append(dll.decode(errors="replace") if isinstance(dll, bytes) else str(dll))
            return serial, ", ".join(parts)

        serial, firmware = await self._run(ask)
        return DeviceIdentity(
            role="interferometer", driver="sios", model=self.model, serial=serial,
            firmware=firmware, address=self.connection,
        )

    async def zero(self) -> None:
        """``IfmSetToZero`` on channels 1–3; also clears the library's beam-break flags."""
        lib, dev = self._require()
        rc = await self._run(lib.IfmSetToZero, dev, IFM_CHANNEL1 | IFM_CHANNEL2 | IFM_CHANNEL3)
        self._check(lib, "IfmSetToZero", rc)


    async def read(self, n: int = 1) -> SampleBatch:
        if n < 1:
            raise ValueError(f"n must be at least 1, got {n}")
        ch: tuple[list[float], list[float], list[float]] = ([], [], [])
        status: list[int] = []
        while len(status) < n:
            lib, dev = self._require()
            got = await self._run(self._drain_blocking, lib, dev, n - len(status))
            for values, word in got:
                for channel, nm in zip(ch, values):
                    channel.append(nm / NM_PER_MM)
                status.append(word)
            if len(status) < n:
                await self.clock.sleep(self.poll_interval_s)
        first = self._index
        self._index += n
        self._seq += 1
        times = [self._t_start + (first + k) / self.sample_rate_hz for k in range(n)]
        return SampleBatch(seq=self._seq, first_index=first, t=times,
                           ch1_mm=ch[0], ch2_mm=ch[1], ch3_mm=ch[2], status=status)

    def _drain_blocking(self, lib: SiosLibrary, dev: int, limit: int) -> list[tuple[list[float], int]]:
        waiting = self._check(lib, "IfmValueCount", lib.IfmValueCount(dev))
        out = []
        for _ in range(min(waiting, limit)):
            self._check(lib, "IfmGetValues", lib.IfmGetValues(dev))
            values = [float(lib.IfmLengthValue(dev, c)) for c in range(CHANNELS)]
            flags = 0
            for c in range(CHANNELS):
                flags |= int(lib.IfmStatus(dev, c))
            out.append((values, _status_word(flags)))
        return out

    async def status_flags(self) -> list[int]:
        """Raw ``IfmStatus`` of each channel (for diagnostics)."""
        lib, dev = self._require()
        return await self._run(lambda: [int(lib.IfmStatus(dev, c)) for c in range(CHANNELS)])

    async def environment(self) -> EnvReading:
        lib, dev = self._require()

        def ask() -> EnvReading:
            air = [float(lib.IfmTemperature(dev, c)) for c in range(CHANNELS)]
            pressure = float(lib.IfmAirPressure(dev, 0))
            humidity = float(lib.IfmHumidity(dev, 0)) if lib.has("IfmHumidity") else self.humidity_pct
            if lib.has("IfmWavelength"):
                wavelength = float(lib.IfmWavelength(dev, 0))
            else:
                n = 1.0 + 7.86e-4 * (pressure / 1000.0) / (273.0 + air[0]) - 1.5e-11 * humidity * (air[0] ** 2 + 160.0)
                wavelength = self.vacuum_wavelength_nm / n
            material = []
            if lib.has("IfmEnvSensorCount") and lib.has("IfmSensorProperty") and lib.has("IfmSensorValue"):
                for sensor in range(max(0, int(lib.IfmEnvSensorCount(dev)))):
                    prop = int(lib.IfmSensorProperty(dev, sensor))
                    if prop & IFM_ENVIR_SENSORMASK == IFM_ENVIR_SENSOR_TEMP_MATERIAL and prop & IFM_ENVIR_VALID:
                        material.append(float(lib.IfmSensorValue(dev, sensor)))
            return EnvReading(time=self.clock.now(), air_temp_c=air, pressure_pa=pressure,
                              humidity_pct=humidity, wavelength_nm=wavelength, material_temp_c=material)

        return await self._run(ask)
