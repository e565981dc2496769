"""SiosInterferometer against a FAKE of the vendor library siosifm (not the real library).

What these prove: the driver's side of the Python/ctypes boundary — which vendor functions
it calls, in which order, with which arguments, on which thread, and how it maps what they
return (nm → mm, status flags → signal status, environment). Nothing about a real SIOS device.
"""

from __future__ import annotations

import asyncio
import threading
from pathlib import Path

import _ctypes
import pytest

from axiscal.daemon.clock import ScaledClock
from axiscal.daemon.drivers.base import ConnectionLost, DriverError, Interferometer
from axiscal.daemon.drivers.sios import SiosConfigError, SiosInterferometer
from axiscal.schemas.telemetry import SIGNAL_BEAM_LOST, SIGNAL_INVALID, SIGNAL_OK

FAKE_PATH = "/opt/sios/libsiosifm.so (FAKE injected by the test)"


def make(fake, connection: str = "usb", rate: float = 1000.0, **kw) -> SiosInterferometer:
    return SiosInterferometer(FAKE_PATH, connection, sample_rate_hz=rate, batch=4,
                              clock=ScaledClock(100.0), library=fake, poll_interval_s=0.01, **kw)


async def test_connect_sequence_and_threads_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary(open_result=7, ready_after=3)
    ifm = make(fake, rate=2000.0)
    assert isinstance(ifm, Interferometer)
    await ifm.connect()
    names = fake.names_called()
    assert names[:3] == ["IfmInit", "IfmOpenUSB", "IfmSetMeasurement"]
    assert names.index("IfmStart") > names.index("IfmSetMeasurement")
    assert names.count("IfmDeviceInfo") >= 3  # waited for "ready" before IfmStart
    _, (dev, flags, owr), _ = fake.calls[2]
    assert (dev, flags, owr) == (7, 0x0700 | 0x0002, 2000.0)  # three channels, length values
    assert all(args[0] == 7 for name, args, _ in fake.calls if name not in ("IfmInit", "IfmOpenUSB"))
    loop_thread = threading.get_ident()
    assert {tid for _, _, tid in fake.calls}.isdisjoint({loop_thread}), "vendor calls must not block the loop"
    await ifm.close()
    assert fake.names_called()[-3:] == ["IfmStop", "IfmCloseDevice", "IfmClose"]


@pytest.mark.parametrize(
    ("connection", "call", "arg"),
    [("usb", "IfmOpenUSB", 0), ("usb:2", "IfmOpenUSB", 2), ("com:COM3", "IfmOpenCOM", 3),
     ("com:5", "IfmOpenCOM", 5), ("network:10.0.0.5", "IfmOpenNetwork", b"10.0.0.5")],
)
async def test_connection_string_selects_open_function_with_fake_siosifm(fake_siosifm, connection, call, arg):
    fake = fake_siosifm.FakeSiosifmLibrary()
    ifm = make(fake, connection)
    await ifm.connect()
    opened = [(name, args) for name, args, _ in fake.calls if name.startswith("IfmOpen")]
    assert opened == [(call, (arg,))]
    await ifm.close()


async def test_cell_config_style_connection_and_address_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary()
    ifm = SiosInterferometer(FAKE_PATH, connection="com", address="COM4", library=fake, clock=ScaledClock(100.0))
    assert ifm.connection == "com:COM4"
    await ifm.connect()
    assert [args for name, args, _ in fake.calls if name == "IfmOpenCOM"] == [(4,)]
    await ifm.close()
    with pytest.raises(SiosConfigError, match="network:HOST"):
        SiosInterferometer(FAKE_PATH, connection="network", address="")


@pytest.mark.parametrize("bad", ["serial", "com:", "com:abc", "network:", "usb:x"])
def test_bad_connection_string_is_a_clear_error(bad):
    with pytest.raises(SiosConfigError, match="usb.*com:PORT.*network:HOST"):
        SiosInterferometer(FAKE_PATH, bad)


async def test_open_failure_names_the_connection_and_releases_the_library_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary(open_result=-12)
    ifm = make(fake, "usb:4")
    with pytest.raises(DriverError, match=r"usb:4.*invalid USB id \(fake text\).*-12"):
        await ifm.connect()
    assert fake.names_called()[-1] == "IfmClose"
    assert "IfmStart" not in fake.names_called()


async def test_values_in_nm_become_mm_on_the_output_word_rate_grid_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary(owr_hz=500)
    ifm = make(fake, rate=1000.0)
    clock = ifm.clock
    before = clock.now()
    await ifm.connect()
    after = clock.now()
    assert ifm.sample_rate_hz == 500.0  # what the device reports wins over what was asked
    for k in range(6):
        fake.push((1e6 * k, 2.5e6 * k, -1e3 * k))
    batch = await ifm.read(4)
    assert batch.ch1_mm == [0.0, 1.0, 2.0, 3.0]
    assert batch.ch2_mm == [0.0, 2.5, 5.0, 7.5]
    assert batch.ch3_mm == pytest.approx([0.0, -0.001, -0.002, -0.003])
    assert batch.status == [SIGNAL_OK] * 4
    assert before <= batch.t[0] <= after
    steps = [b - a for a, b in zip(batch.t, batch.t[1:])]
    assert steps == pytest.approx([1 / 500] * 3, abs=1e-6)  # epoch floats: ~0.2 µs resolution

    # a read blocks until the samples exist: 2 are queued, 3 more arrive later
    async def deliver_later():
        await asyncio.sleep(0.05)
        for k in range(6, 9):
            fake.push((1e6 * k, 0.0, 0.0))

    feeder = asyncio.create_task(deliver_later())
    second = await ifm.read(5)
    await feeder
    assert second.ch1_mm == [4.0, 5.0, 6.0, 7.0, 8.0]
    assert (second.seq, second.first_index) == (batch.seq + 1, 4)
    assert second.t[0] == pytest.approx(batch.t[0] + 4 / 500, abs=1e-6)
    await ifm.close()


async def test_zero_uses_channel_mask_and_clears_beam_break_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary()
    ifm = make(fake)
    await ifm.connect()
    fake.push((1000.0, 2000.0, 3000.0))
    fake.push((1000.0, 2000.0, 3000.0), status=fake_siosifm.IFM_STATUS_BEAMBREAK_LEVEL)
    fake.push((1000.0, 2000.0, 3000.0))  # beam back, but the library keeps the flag
    first = await ifm.read(3)
    assert first.status[0] == SIGNAL_OK
    assert first.status[1] == first.status[2] == SIGNAL_BEAM_LOST | SIGNAL_INVALID

    await ifm.zero()
    assert [args for name, args, _ in fake.calls if name == "IfmSetToZero"] == [(3, 0x07)]
    fake.push((1500.0, 2000.0, 2500.0))
    after = await ifm.read(1)
    assert after.status == [SIGNAL_OK]
    assert after.ch1_mm == pytest.approx([0.0005]) and after.ch3_mm == pytest.approx([-0.0005])
    await ifm.close()


async def test_environment_and_identity_mapping_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary()
    ifm = make(fake)
    await ifm.connect()
    env = await ifm.environment()
    assert env.air_temp_c == [20.1, 20.2, 20.3]
    assert env.pressure_pa == 100_900.0
    assert env.humidity_pct == 41.0
    assert env.wavelength_nm == 632.81
    assert env.material_temp_c == [20.6]  # only valid material sensors, not air or stale ones
    ident = await ifm.identity()
    assert (ident.role, ident.driver, ident.serial, ident.address) == ("interferometer", "sios", "424242", "usb")
    assert "217" in ident.firmware and "siosifm FAKE" in ident.firmware
    await ifm.close()


async def test_without_optional_functions_environment_falls_back_to_configuration_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmWithout("IfmHumidity", "IfmWavelength", "IfmEnvSensorCount", "IfmDeviceInfo")
    ifm = make(fake, humidity_pct=55.0, vacuum_wavelength_nm=632.99)
    await ifm.connect()
    env = await ifm.environment()
    assert env.humidity_pct == 55.0
    assert 632.7 < env.wavelength_nm < 632.99  # air index > 1 shortens it, by ~2.7e-4
    assert env.material_temp_c == []
    await ifm.close()


async def test_samples_stream_ends_on_close_with_fake_siosifm(fake_siosifm):
    fake = fake_siosifm.FakeSiosifmLibrary()
    ifm = make(fake)
    await ifm.connect()
    for k in range(8):
        fake.push((float(k), 0.0, 0.0))
    seen = []
    async for batch in ifm.samples():
        seen.append(batch)
        if len(seen) == 2:
            await ifm.close()
    assert [b.first_index for b in seen] == [0, 4]
    with pytest.raises(ConnectionLost, match="not connected"):
        await ifm.read(1)


def test_missing_library_names_the_path_and_the_setting(tmp_path):
    path = tmp_path / "nowhere" / "libsiosifm.so"
    ifm = SiosInterferometer(path, "usb")
    with pytest.raises(SiosConfigError) as info:
        asyncio.run(ifm.connect())
    assert str(path) in str(info.value) and "library_path" in str(info.value)


async def test_a_file_that_is_not_a_library_is_a_clear_error(tmp_path):
    path = tmp_path / "libsiosifm.so"
    path.write_text("not a shared object")
    with pytest.raises(SiosConfigError, match="cannot load the SIOS library"):
        await SiosInterferometer(path, "usb").connect()


async def test_a_real_shared_library_without_the_functions_is_named():
    """Loads a real shared object through ctypes (Python's own _ctypes module), not siosifm."""
    path = Path(_ctypes.__file__)
    with pytest.raises(SiosConfigError) as info:
        await SiosInterferometer(path, "network:host").connect()
    message = str(info.value)
    assert str(path) in message
    for name in ("IfmInit", "IfmOpenNetwork", "IfmGetValues", "IfmAirPressure"):
        assert name in message
    assert "IfmOpenCOM" not in message  # only the open function the connection needs


async def test_fake_siosifm_lacking_a_function_is_named(fake_siosifm):
    with pytest.raises(SiosConfigError, match="lacks IfmAirPressure"):
        await make(fake_siosifm.FakeSiosifmWithout("IfmAirPressure")).connect()
    with pytest.raises(SiosConfigError, match="lacks IfmOpenCOM"):
        await make(fake_siosifm.FakeSiosifmWithout("IfmOpenCOM"), "com:1").connect()
    ok = make(fake_siosifm.FakeSiosifmWithout("IfmOpenCOM"), "usb")
    await ok.connect()
    await ok.close()
