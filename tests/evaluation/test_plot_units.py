"""The environment plot reads pressure as the certificate's tables do (hPa, issue 15 item 7)."""

from __future__ import annotations

import numpy as np

from axiscal.evaluation import plots
from axiscal.schemas.metrics import ENVIRONMENT


def test_the_environment_plot_shows_air_pressure_in_hpa():
    minutes = np.array([0.0, 1.0, 2.0])
    cols = {"air_temp_c": np.array([20.1, 20.2, 20.3]), "pressure_pa": np.array([98605.0, 98606.0, 98610.0])}
    fig, update = plots._build_environment(tuple(cols))
    update((minutes, cols))
    pressure_axis = fig.axes[1]
    assert pressure_axis.get_ylabel() == f"air pressure ({ENVIRONMENT['pressure_pa'].unit})" == "air pressure (hPa)"
    np.testing.assert_allclose(pressure_axis.lines[0].get_ydata(), [986.05, 986.06, 986.10])
