"""FAKE of the SIOS vendor library ``siosifm`` — NOT the real library, and not a SIOS device.

A plain Python object with the same function names and argument order the driver calls,
behaving as the public examples of the library describe (see the ASSUMPTIONS in
``axiscal.daemon.drivers.sios``): ``IfmValueCount`` counts queued samples, ``IfmGetValues``
makes the oldest one current, ``IfmLengthValue`` reads it in nm, ``IfmStatus`` flags stay
set until ``IfmSetToZero``. Tests pass it to the driver in place of the ctypes CDLL; what
they prove is the driver's side of that boundary, nothing about the real device.
"""

from __future__ import annotations

import threading
from collections import deque
from typing import Any

IFM_STATUS_BEAMBREAK_LEVEL = 0x0002


class FakeSiosifmLibrary:
    """FAKE siosifm: records every call (name, args, thread id); samples are pushed by the test."""

    def __init__(self, *, open_result: int = 3, init_result: int = 0, owr_hz: int | None = None,
                 ready_after: int = 2):
        self.calls: list[tuple[str, tuple[Any, ...], int]] = []
        self.open_result = open_result
        self.init_result = init_result
        self.owr_hz = owr_hz
        self.ready_after = ready_after
        self.started = False
        self.measurement: tuple[int, int, float] | None = None
        self.queue: deque[tuple[tuple[float, float, float], int]] = deque()
        self.current_nm = (0.0, 0.0, 0.0)
        self.offset_nm = (0.0, 0.0, 0.0)
        self.raw_nm = (0.0, 0.0, 0.0)
        self.status = [0, 0, 0]
        self.temperature_c = [20.1, 20.2, 20.3]
        self.pressure_pa = 100_900.0
        self.humidity_pct = 41.0
        self.wavelength_nm = 632.81
        self.material_sensors = [(0x40 | 0x0100, 20.6), (0x10 | 0x0100, 20.15), (0x40, 99.0)]
        self._info_calls = 0

    # -- test controls (not vendor functions) --
    def push(self, ch_nm: tuple[float, float, float], status: int = 0) -> None:
        """Queue one sample as the device would deliver it (raw counter values in nm)."""
        self.queue.append((ch_nm, status))

    def names_called(self) -> list[str]:
        return [name for name, _, _ in self.calls]

    def _log(self, name: str, *args: Any) -> None:
        self.calls.append((name, args, threading.get_ident()))

    # -- vendor function names --
    def IfmInit(self) -> int:
        self._log("IfmInit")
        return self.init_result

    def IfmOpenUSB(self, unique_id: int) -> int:
        self._log("IfmOpenUSB", unique_id)
        return self.open_result

    def IfmOpenCOM(self, port: int) -> int:
        self._log("IfmOpenCOM", port)
        return self.open_result

    def IfmOpenNetwork(self, host: bytes) -> int:
        self._log("IfmOpenNetwork", host)
        assert isinstance(host, bytes), "c_char_p wants bytes"
        return self.open_result

    def IfmSetMeasurement(self, dev: int, flags: int, owr: float) -> int:
        self._log("IfmSetMeasurement", dev, flags, owr)
        self.measurement = (dev, flags, owr)
        return 0

    def IfmDeviceInfo(self, dev: int, what: int) -> int:
        self._log("IfmDeviceInfo", dev, what)
        if what == 11:  # ready
            self._info_calls += 1
            return int(self._info_calls >= self.ready_after)
        if what == 2:  # output word rate
            return self.owr_hz if self.owr_hz is not None else int(self.measurement[2])
        if what == 9:
            return 424242
        return 0

    def IfmStart(self, dev: int) -> int:
        self._log("IfmStart", dev)
        self.started = True
        return 0

    def IfmStop(self, dev: int) -> int:
        self._log("IfmStop", dev)
        self.started = False
        return 0

    def IfmCloseDevice(self, dev: int) -> None:
        self._log("IfmCloseDevice", dev)

    def IfmClose(self) -> None:
        self._log("IfmClose")

    def IfmSetToZero(self, dev: int, mask: int) -> int:
        self._log("IfmSetToZero", dev, mask)
        self.offset_nm = tuple(r if mask & (1 << c) else o
                               for c, (r, o) in enumerate(zip(self.raw_nm, self.offset_nm)))  # type: ignore[assignment]
        self.status = [0, 0, 0]
        return 0

    def IfmValueCount(self, dev: int) -> int:
        self._log("IfmValueCount", dev)
        return len(self.queue) if self.started else 0

    def IfmGetValues(self, dev: int) -> int:
        self._log("IfmGetValues", dev)
        ch, status = self.queue.popleft()
        self.raw_nm = ch
        self.current_nm = tuple(c - o for c, o in zip(ch, self.offset_nm))  # type: ignore[assignment]
        if status:
            self.status = [s | status for s in self.status]
        return 0

    def IfmLengthValue(self, dev: int, channel: int) -> float:
        self._log("IfmLengthValue", dev, channel)
        return self.current_nm[channel]

    def IfmStatus(self, dev: int, channel: int) -> int:
        self._log("IfmStatus", dev, channel)
        return self.status[channel]

    def IfmTemperature(self, dev: int, channel: int) -> float:
        self._log("IfmTemperature", dev, channel)
        return self.temperature_c[channel]

    def IfmAirPressure(self, dev: int, channel: int) -> float:
        self._log("IfmAirPressure", dev, channel)
        return self.pressure_pa

    def IfmHumidity(self, dev: int, channel: int) -> float:
        self._log("IfmHumidity", dev, channel)
        return self.humidity_pct

    def IfmWavelength(self, dev: int, channel: int) -> float:
        self._log("IfmWavelength", dev, channel)
        return self.wavelength_nm

    def IfmEnvSensorCount(self, dev: int) -> int:
        return len(self.material_sensors)

    def IfmSensorProperty(self, dev: int, sensor: int) -> int:
        return self.material_sensors[sensor][0]

    def IfmSensorValue(self, dev: int, sensor: int) -> float:
        return self.material_sensors[sensor][1]

    def IfmGetErrorString(self, code: int) -> bytes:
        return {-12: b"invalid USB id (fake text)"}.get(code, b"")

    def IfmFirmwareVersion(self, dev: int) -> int:
        return 217

    def IfmDLLVersionString(self) -> bytes:
        return b"siosifm FAKE 0.0"


class FakeSiosifmWithout(FakeSiosifmLibrary):
    """FAKE siosifm that lacks some functions (as an old or wrong library would)."""

    def __init__(self, *missing: str, **kw: Any):
        super().__init__(**kw)
        self._missing = set(missing)

    def __getattribute__(self, name: str) -> Any:
        if name.startswith("Ifm") and name in object.__getattribute__(self, "_missing"):
            raise AttributeError(name)
        return object.__getattribute__(self, name)
