"""The simulated weather station's reading computes each slow term once (issue 16 goal 1), with the same numbers."""

from __future__ import annotations

import math

import numpy as np

from axiscal.daemon.clock import LockstepClock
from axiscal.daemon.sim.environment import SimEnvironment
from axiscal.daemon.sim import noise
from axiscal.daemon.sim_model import EnvironmentModel
from axiscal.schemas import EnvReading


def _reference(env: SimEnvironment, t: float) -> EnvReading:
    """The reading as it was computed before: every value through its own public method."""
    m, s = env.model, env.seed
    sec = int(math.floor(t - env._t0))

    def nz(stream: int, k: int, sigma: float) -> float:
        return sigma * noise.normal1(s, stream, sec * 16 + k)

    air = [round(float(env.air_temp_c(t, i)[0]) + nz(noise.STREAM_ENV_AIR, i, m.sensor_noise_c), 4) for i in range(m.air_sensors)]
    mat = [round(float(env.material_temp_c(t, i)[0]) + nz(noise.STREAM_ENV_MATERIAL, i, m.sensor_noise_c), 4) for i in range(m.material_sensors)]
    p = float(env.pressure_pa(t)[0]) + nz(noise.STREAM_ENV_PRESSURE, 0, 0.5)
    h = float(env.humidity_pct(t)[0]) + nz(noise.STREAM_ENV_HUMIDITY, 0, 0.1)
    wl = float(env.wavelength_nm(t)[0])
    return EnvReading(time=t, air_temp_c=air, pressure_pa=round(p, 1), humidity_pct=round(h, 2), wavelength_nm=round(wl, 6), material_temp_c=mat)


def test_readings_are_the_per_method_values_and_each_slow_term_is_computed_once(monkeypatch):
    rng = np.random.default_rng(5)
    for seed, model in ((0, EnvironmentModel()), (3, EnvironmentModel(air_sensors=3, material_sensors=2))):
        clock = LockstepClock(1e4, start=1_800_000_000.0)
        env = SimEnvironment(clock, seed, model)
        for t in clock.now() + np.concatenate([[0.0, 0.5, 1.0, 3600.0], rng.uniform(0, 86_400.0, 300)]):
            assert env.reading(float(t)) == _reference(env, float(t))
    calls = []
    real = SimEnvironment._slow
    monkeypatch.setattr(SimEnvironment, "_slow", lambda self, *a: calls.append(a) or real(self, *a))
    env.reading(clock.now() + 10.0)
    assert len(calls) == 4  # air, material, pressure, humidity (was 8: per sensor, and again for the wavelength)
