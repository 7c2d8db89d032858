"""The diagnosis plot draws the residual the named cause's fitted extension predicts over the points."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import benchkit.diagnose.plots as dplots
from benchkit.diagnose.causes import test_causes as run_cause_tests

FITTED = "fitted extension's predicted residual"


@pytest.fixture
def captured(monkeypatch):
    figs = []
    monkeypatch.setattr(dplots, "atomic_write_png", lambda path, fig: figs.append(fig) or Path(path))
    yield figs
    import matplotlib.pyplot as plt

    for f in figs:
        plt.close(f)


def _samples(n_per_test: int = 300, seed: int = 0) -> pd.DataFrame:
    """Replayed samples of three constant-speed tests whose oil warms 60 -> 100 °C; the torque
    residual is an oil effect of 0.004 per K on the map loss, plus noise; nothing else."""
    rng = np.random.default_rng(seed)
    parts = []
    for k, u in enumerate((50.0, 80.0, 110.0)):
        oil = np.linspace(60.0, 100.0, n_per_test)
        loss = 5.0 + 0.05 * u + rng.normal(0, 0.3, n_per_test)
        parts.append(pd.DataFrame({
            "test": f"t{k}", "speed_kmh": u + rng.normal(0, 0.2, n_per_test), "gear_m": 0.1,
            "oil_temp_c": oil, "map_loss_nm": loss, "interp_minus_piecewise_nm": rng.normal(0, 0.2, n_per_test),
            "torque_residual_nm": 0.004 * loss * (oil - 80.0) + rng.normal(0, 0.05, n_per_test),
            "dfuel_dtorque_lph_per_nm": 0.02, "fuel_rate_lph": 5.0, "fuel_model_lph": 5.0,
            "fuel_at_model_ratio_lph": 5.0, "engine_torque_nm": rng.uniform(60, 100, n_per_test),
            "fuel_residual_rel": rng.normal(0, 1e-3, n_per_test), "ratio_residual_log": rng.normal(0, 1e-3, n_per_test)}))
    return pd.concat(parts, ignore_index=True)


CONDITIONS = [{"condition": "const90", "mode": "cruise", "held_out": False, "forecast_l_per_100km": 5.0,
               "measured_l_per_100km": 5.2, "extended_l_per_100km": 5.1}]


def test_ratio_tracking_curve_is_the_fitted_line_through_the_bins(tmp_path, captured):
    u = np.arange(100.0)  # 25 bins of 4 samples: bin means of u are 1.5, 5.5, ..., 97.5
    s = pd.DataFrame({"speed_kmh": u, "ratio_residual_log": 0.02 + 0.001 * u})
    dplots.plot_diagnosis(s, CONDITIONS, "ratio_tracking", tmp_path,
                          {"log_ratio_bias": 0.02, "log_ratio_per_kmh": 0.001})
    line = next(ln for ln in captured[0].axes[0].lines if ln.get_label() == FITTED)
    x, y = line.get_data()
    np.testing.assert_allclose(x, 1.5 + 4 * np.arange(25))
    # by hand: 0.02 + 0.001 x 1.5 = 0.0215 in the first bin, 0.02 + 0.001 x 97.5 = 0.1175 in the last
    assert y[0] == pytest.approx(0.0215, abs=1e-12) and y[-1] == pytest.approx(0.1175, abs=1e-12)


def test_no_curve_without_a_named_cause(tmp_path, captured):
    s = _samples()
    dplots.plot_diagnosis(s, CONDITIONS, "none", tmp_path)
    assert not any(ln.get_label() == FITTED for ln in captured[0].axes[0].lines)


def test_oil_curve_is_what_the_cause_test_fitted(tmp_path, captured):
    s = _samples()
    oil = next(t for t in run_cause_tests(s, 200.0) if t.cause == "oil_temperature")
    # the fit recovers the 0.004 / K it was made with (noise 0.05 N·m on ~900 samples: 2 % is ample)
    assert oil.effect["loss_change_per_k"] == pytest.approx(0.004, rel=0.02)
    truth = 0.004 * s["map_loss_nm"] * (s["oil_temp_c"] - 80.0)
    pred = dplots.fitted_residual("oil_temperature", oil.effect, s)
    assert np.abs(pred - truth).max() < 0.02 * np.abs(truth).max()  # the same 2 %, through the same formula
    dplots.plot_diagnosis(s, CONDITIONS, "oil_temperature", tmp_path, oil.effect)
    line = next(ln for ln in captured[0].axes[0].lines if ln.get_label() == FITTED)
    bx, by = line.get_data()
    order = np.argsort(s["oil_temp_c"].to_numpy(), kind="stable")
    first = order[:36]  # the first of 25 bins of 900 samples, by oil temperature
    assert bx[0] == pytest.approx(s["oil_temp_c"].to_numpy()[first].mean())
    assert by[0] == pytest.approx(pred[first].mean())


def test_every_cause_has_a_fitted_residual_and_a_covariate():
    from benchkit.diagnose.causes import CAUSES

    assert set(dplots.FITTED_RESIDUAL) == set(CAUSES) == set(dplots.COVARIATE)


def test_oil_curve_is_the_extensions_no_load_law_once_fitted(captured):
    """With the extension's coefficient (``no_load_change_per_k``) the curve is its law:
    k x the map's no-load loss x (oil - 80 °C), written here by hand."""
    s = _samples().assign(map_no_load_loss_nm=lambda d: 0.6 * d["map_loss_nm"])
    e = {"loss_change_per_k": 0.004, "no_load_change_per_k": 0.0067}
    want = 0.0067 * 0.6 * s["map_loss_nm"].to_numpy() * (s["oil_temp_c"].to_numpy() - 80.0)
    np.testing.assert_allclose(dplots.fitted_residual("oil_temperature", e, s), want, rtol=1e-12)

