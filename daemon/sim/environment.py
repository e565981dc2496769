"""The air and the machine around the axis: slowly drifting, as in a workshop without air-conditioning.

Values are smooth functions of time (sums of slow sinusoids with seed-derived phases)
plus sensor noise hashed from the second since the start, so any instant can be evaluated again and
gives the same reading. Defaults follow the seed's appendix B: about 21.13–21.16 °C
and 986 hPa.
"""

from __future__ import annotations

import math

import numpy as np

from axiscal.daemon.clock import Clock, WallClock
from axiscal.daemon.sim_model import EnvironmentModel
from axiscal.physics.refraction import air_wavelength_nm
from axiscal.schemas import EnvReading

from . import noise


class SimEnvironment:
    """Air temperature(s), pressure, humidity, wavelength and material temperature(s) over time."""

    def __init__(self, clock: Clock | None = None, seed: int = 0, model: EnvironmentModel | None = None):
        self.clock = clock or WallClock()
        self.seed = int(seed)
        self.model = model or EnvironmentModel()
        rng = np.random.default_rng([self.seed, 7])
        self._phase = rng.uniform(0, 2 * math.pi, 8)
        self._t0 = self.clock.now()

    def _slow(self, t, k: int, period: float) -> np.ndarray:
        ph = self._phase
        x = 2 * np.pi * (np.asarray(t) - self._t0) / period
        return 0.8 * np.sin(x + ph[k]) + 0.2 * np.sin(2.7 * x + ph[k + 1])

    def air_temp_c(self, t=None, sensor: int = 0) -> np.ndarray:
        m = self.model
        t = np.atleast_1d(self.clock.now() if t is None else np.asarray(t, dtype=np.float64))
        return m.air_temp_c + 0.004 * sensor + m.air_temp_swing_c * self._slow(t, 0, m.air_temp_period_s)

    def material_temp_c(self, t=None, sensor: int = 0) -> np.ndarray:
        """Material follows the air with a lag (a quarter period) and a smaller swing."""
        m = self.model
        t = np.atleast_1d(self.clock.now() if t is None else np.asarray(t, dtype=np.float64))
        lag = m.air_temp_period_s / 4
        return m.material_temp_c + 0.003 * sensor + m.material_temp_swing_c * self._slow(t - lag, 0, m.air_temp_period_s)

    def pressure_pa(self, t=None) -> np.ndarray:
        m = self.model
        t = np.atleast_1d(self.clock.now() if t is None else np.asarray(t, dtype=np.float64))
        return m.pressure_pa + m.pressure_swing_pa * self._slow(t, 2, m.pressure_period_s)

    def humidity_pct(self, t=None) -> np.ndarray:
        m = self.model
        t = np.atleast_1d(self.clock.now() if t is None else np.asarray(t, dtype=np.float64))
        return m.humidity_pct + m.humidity_swing_pct * self._slow(t, 4, 2.3 * m.air_temp_period_s)

    def wavelength_nm(self, t=None) -> np.ndarray:
        t = np.atleast_1d(self.clock.now() if t is None else np.asarray(t, dtype=np.float64))
        return air_wavelength_nm(self.model.vacuum_wavelength_nm, self.air_temp_c(t), self.pressure_pa(t), self.humidity_pct(t))

    def reading(self, t: float | None = None) -> EnvReading:
        """What the weather station reports at ``t``: the true values plus sensor noise of that second."""
        m = self.model
        t = float(self.clock.now() if t is None else t)
        sec = int(math.floor(t - self._t0))  # counted from the start: the same noise in every session
        s = self.seed

        def nz(stream: int, k: int, sigma: float) -> float:
            return sigma * noise.normal1(s, stream, sec * 16 + k)

        # each slow term once per reading: the sensors of a kind share it, and the wavelength uses the
        # air (sensor 0), pressure and humidity values of the same instant — the expressions of
        # air_temp_c, material_temp_c, pressure_pa, humidity_pct and wavelength_nm with the same
        # operands, so the same numbers (4 sinusoid pairs instead of 8 per reading; issue 16 goal 1)
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        air_swing = m.air_temp_swing_c * self._slow(tt, 0, m.air_temp_period_s)
        mat_swing = m.material_temp_swing_c * self._slow(tt - m.air_temp_period_s / 4, 0, m.air_temp_period_s)
        pressure, humidity = self.pressure_pa(tt), self.humidity_pct(tt)
        air = [round(float((m.air_temp_c + 0.004 * i + air_swing)[0]) + nz(noise.STREAM_ENV_AIR, i, m.sensor_noise_c), 4)
               for i in range(m.air_sensors)]
        mat = [round(float((m.material_temp_c + 0.003 * i + mat_swing)[0]) + nz(noise.STREAM_ENV_MATERIAL, i, m.sensor_noise_c), 4)
               for i in range(m.material_sensors)]
        p = float(pressure[0]) + nz(noise.STREAM_ENV_PRESSURE, 0, 0.5)
        h = float(humidity[0]) + nz(noise.STREAM_ENV_HUMIDITY, 0, 0.1)
        wl = float(air_wavelength_nm(m.vacuum_wavelength_nm, m.air_temp_c + 0.004 * 0 + air_swing, pressure, humidity)[0])
        return EnvReading(time=t, air_temp_c=air, pressure_pa=round(p, 1), humidity_pct=round(h, 2), wavelength_nm=round(wl, 6), material_temp_c=mat)
