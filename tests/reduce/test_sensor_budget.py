"""The torque sensors' part of the uncertainty budget, by hand, in both readings of the class.

A data sheet's accuracy class is a percentage of the full scale (``accuracy_of`` ``full_scale``,
the default); a rig whose calibration leaves a gain error says ``reading``. The same class gives
very different budgets at low torque, so the reading a campaign states must be the one applied.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from benchkit.io.campaign_meta import SensorSpec
from benchkit.reduce.points import sensor_uncertainty

R3 = math.sqrt(3.0)


def _sensors(of: str | None):
    extra = {} if of is None else {"accuracy_of": of}
    return {"input_torque_nm": SensorSpec(full_scale=500.0, accuracy_class_pct=0.05, **extra),
            "output_torque_nm": SensorSpec(full_scale=1500.0, accuracy_class_pct=0.1, **extra)}


def test_full_scale_is_the_default_and_the_data_sheet_reading():
    """0.05 % of 500 N·m and 0.1 % of 1500 N·m, rectangular, the output referred through i i0 = 4."""
    assert SensorSpec(full_scale=500.0, accuracy_class_pct=0.05).accuracy_of == "full_scale"
    u_loss, u_eff = sensor_uncertainty(_sensors(None), np.array([20.0, 200.0]), np.array([4.0, 4.0]),
                                       np.array([0.8, 0.9]))
    u_in, u_out = 0.25 / R3, 1.5 / R3
    np.testing.assert_allclose(u_loss, math.hypot(u_in, u_out / 4.0), rtol=1e-12)  # the same at any torque
    np.testing.assert_allclose(u_eff, [math.hypot(0.8 * u_in / 20.0, u_out / (20.0 * 4.0)),
                                       math.hypot(0.9 * u_in / 200.0, u_out / (200.0 * 4.0))], rtol=1e-12)
    u_default, _ = sensor_uncertainty(_sensors("full_scale"), np.array([20.0]), np.array([4.0]), np.array([0.8]))
    assert u_default[0] == pytest.approx(u_loss[0], rel=1e-15)


def test_reading_is_a_gain_tolerance():
    """g_in <= 0.05 %, g_out <= 0.1 %: the loss is off by T_H,in (g_in - eta g_out)."""
    u_loss, u_eff = sensor_uncertainty(_sensors("reading"), np.array([20.0, 200.0]), np.array([4.0, 4.0]),
                                       np.array([0.8, 0.9]))
    g_in, g_out = 0.0005 / R3, 0.001 / R3
    np.testing.assert_allclose(u_loss, [20.0 * math.hypot(g_in, 0.8 * g_out), 200.0 * math.hypot(g_in, 0.9 * g_out)],
                               rtol=1e-12)
    np.testing.assert_allclose(u_eff, [0.8 * math.hypot(g_in, g_out), 0.9 * math.hypot(g_in, g_out)], rtol=1e-12)
    full, _ = sensor_uncertainty(_sensors(None), np.array([20.0]), np.array([4.0]), np.array([0.8]))
    assert u_loss[0] < 0.1 * full[0]  # at 20 N·m a gain tolerance is a tenth of the data-sheet budget


def test_an_unknown_reading_is_refused():
    with pytest.raises(ValueError, match="accuracy_of"):
        SensorSpec(full_scale=500.0, accuracy_class_pct=0.05, accuracy_of="percent")
