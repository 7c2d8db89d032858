"""Fleet-level fuel models fitted on stored per-car forecasts: the baseline and its extensions.

Every model here scales the simulated fuel of each car; none simulates again, and nothing is
fitted per car. A model is

    fuel'_bag = k_car fuel_bag,                    k_car = exp(b0 + sum_c b_c (x_c,car - mean x_c))
    fuel'_bag1 = k_car (fuel_bag1 + p I_car(tau))  (with the cold-start extension)
    fuel'_bag1 = k_car (fuel_bag1 + a J_car(c, w))  (with the physical warm-up instead)

where ``fuel_bag`` is benchkit's forecast of that bag with the generic car (``fleet.run``),
``I_car(tau)`` and ``J_car(c, w)`` the stored cold-start integrals, and the b, p, tau, a, c and
w are fleet-wide.

* baseline: ``b0`` alone, one fleet-wide fuel-map factor (the bundled 1991 engine map against
  2022 engines);
* an attribute extension (``n_v_ratio``, ``engine_size``, ...): adds one slope ``b_c`` on a
  column of the fleet table;
* ``cold_start``: the warm-up penalty fuel_rate (1 + p exp(-t / tau)) in the cold-start bag;
* ``cold_start_warmup``: the physical alternative, fuel_rate (1 + a w(T(t))) along the engine
  temperature T that the bag's fuel energy drives (:mod:`benchkit.fleet.warmup`); the warm-up
  scale c (heat capacity per litre) and the shape w by grid, a closed-form per grid point.

The hot-engine factor is fitted on the hot measurements only (HWFET, FTP bags 2 and 3: no cold
start involved), in log space, by a Huber M-estimator (statsmodels ``RLM``, tuning 1.345), so
that a few cars far outside what a generic car can describe (in the EPA file, the Subaru WRX,
forecast 39..56 % too economical) do not move every other car's factor. The cold-start penalty
is then fitted on bag 1 given that factor (least squares in relative error, p closed-form per
tau on a grid).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, TypeVar

import numpy as np
import pandas as pd
import statsmodels.api as sm

from benchkit.fleet.attributes import ATTRIBUTES, awd_flag, with_attributes  # noqa: F401 - re-exported
from benchkit.fleet.run import L100KM_MPG, TAUS_S, mpg
from benchkit.fleet.warmup import HEAT_CAPACITIES_KJ_PER_K_L, SHAPES, warmup_column

COLD_W, HOT_W = 0.43, 0.57  # EPA's FTP composite weights of the cold- and hot-start UDDS
#: the hot measurements the fuel factor is fitted on: (forecast fuel, distance, measured mpg)
HOT = (
    ("hwfet_fuel_l", "hwfet_km", "hwfet_mpg"),
    ("bag2_fuel_l", "bag2_km", "ftp_bag2_mpg"),
    ("bag3_fuel_l", "bag3_km", "ftp_bag3_mpg"),
)
HUBER_T = 1.345  # statsmodels' default: 95 % efficiency at normal errors
#: how the hot fuel factor is fitted (``fit_model(..., estimator=...)``): name -> statsmodels norm.
#: ``huber`` is benchkit's; ``least_squares`` is kept to show what the outliers do to a mean fit.
FUEL_ESTIMATORS = {"huber": lambda: sm.robust.norms.HuberT(t=HUBER_T), "least_squares": sm.robust.norms.LeastSquares}
MODEL_FORMAT = "benchkit-fleet-model/1"


def measured_fuel_l(mpg, km):
    """Fuel [L] over ``km`` at ``mpg``."""
    return km * L100KM_MPG / (100.0 * mpg)


@dataclass
class Prediction:
    """Per-car forecasts [mpg] of one fitted model (``urban``: the hot UDDS, bags 2 and 3)."""

    bag1: np.ndarray
    bag2: np.ndarray
    bag3: np.ndarray
    ftp: np.ndarray
    hwfet: np.ndarray
    urban: np.ndarray


#: the stored per-car forecast figures a model scales: fuel [L] of each FTP bag and of HWFET
FUELS = ("bag1", "bag2", "bag3", "hwfet")


def predicted_fuels(t: pd.DataFrame, factor, bag1_extra_l=0.0) -> dict[str, np.ndarray]:
    """Per-car fuel [L] of each of :data:`FUELS` from the stored per-car figures with per-car
    factors and a cold-start excess ``bag1_extra_l`` [L] per car (before the factor)."""
    f = np.asarray(factor, dtype=float)
    out = {k: f * t[f"{k}_fuel_l"].to_numpy(float) for k in FUELS}
    out["bag1"] = f * (t["bag1_fuel_l"].to_numpy(float) + bag1_extra_l)
    return out


def ftp_l_per_km(t: pd.DataFrame, fuel: dict[str, np.ndarray]) -> np.ndarray:
    """The FTP-75 composite fuel [L/km] of per-bag fuels [L]: EPA's weighting of the cold- and
    hot-start UDDS (linear in the bag fuels)."""
    d1, d2, d3 = (t[f"bag{k}_km"].to_numpy(float) for k in (1, 2, 3))
    return COLD_W * (fuel["bag1"] + fuel["bag2"]) / (d1 + d2) + HOT_W * (fuel["bag3"] + fuel["bag2"]) / (d3 + d2)


def prediction_from_fuels(t: pd.DataFrame, fuel: dict[str, np.ndarray]) -> Prediction:
    """The :class:`Prediction` [mpg] of per-car fuels [L] of :data:`FUELS`."""
    d1, d2, d3 = (t[f"bag{k}_km"].to_numpy(float) for k in (1, 2, 3))
    return Prediction(
        mpg(fuel["bag1"], d1),
        mpg(fuel["bag2"], d2),
        mpg(fuel["bag3"], d3),
        L100KM_MPG / (100.0 * ftp_l_per_km(t, fuel)),
        mpg(fuel["hwfet"], t["hwfet_km"].to_numpy(float)),
        mpg(fuel["bag2"] + fuel["bag3"], d2 + d3),
    )


def predict(t: pd.DataFrame, factor, bag1_extra_l=0.0) -> Prediction:
    """Forecasts from the stored per-car figures with per-car factors and a cold-start excess
    ``bag1_extra_l`` [L] per car (before the factor)."""
    return prediction_from_fuels(t, predicted_fuels(t, factor, bag1_extra_l))


@dataclass
class HotFactor:
    """k_car = exp(b0 + sum_c b_c (x_c - x0_c)), fitted on the hot measurements."""

    b0: float
    slopes: dict[str, float] = field(default_factory=dict)
    x0: dict[str, float] = field(default_factory=dict)

    def factor(self, t: pd.DataFrame) -> np.ndarray:
        """Per-car factor; a car without a value of an attribute gets the fleet's mean value."""
        z = np.full(len(t), self.b0)
        for c, b in self.slopes.items():
            x = t[c].to_numpy(float)
            z = z + b * np.where(np.isnan(x), 0.0, x - self.x0[c])
        return np.exp(z)


def fit_hot_factor(t: pd.DataFrame, columns: tuple[str, ...] = (), estimator: str = "huber") -> HotFactor:
    """M-estimator (``estimator`` of :data:`FUEL_ESTIMATORS`) fit of log(measured / forecast fuel)
    over HWFET and bags 2, 3 on ``columns`` (on the cars that have a value of every column; a
    constant column gets no slope)."""
    if estimator not in FUEL_ESTIMATORS:
        raise ValueError(f"fuel-factor estimator {estimator!r}: one of {sorted(FUEL_ESTIMATORS)}")
    ys, xs = [], []
    x_all = t[list(columns)].to_numpy(float).reshape(len(t), len(columns))
    for fuel, km, measured in HOT:  # the cars with this measurement and every column (numpy: fitted often)
        m = t[measured].to_numpy(float)
        ok = ~np.isnan(m) & ~np.isnan(x_all).any(axis=1)
        ys.append(np.log(measured_fuel_l(m[ok], t[km].to_numpy(float)[ok]) / t[fuel].to_numpy(float)[ok]))
        xs.append(x_all[ok])
    y, x = np.concatenate(ys), np.vstack(xs)
    x0 = x.mean(axis=0)
    design = np.column_stack([np.ones(len(y)), x - x0])
    keep = [0] + [j + 1 for j in range(len(columns)) if np.ptp(x[:, j]) > 0]  # a constant column has no slope
    if y.size == 0:
        raise ValueError("no car with a hot measurement (HWFET, FTP bag 2 or 3) to fit the fuel factor on")
    beta = sm.RLM(y, design[:, keep], M=FUEL_ESTIMATORS[estimator]()).fit().params
    slopes = {columns[j - 1]: float(b) for j, b in zip(keep[1:], beta[1:])}
    return HotFactor(float(beta[0]), slopes, {c: float(x0[columns.index(c)]) for c in slopes})


K = TypeVar("K")


def _fit_bag1_gain(t: pd.DataFrame, factor: np.ndarray, columns: dict[K, str]) -> tuple[float, K]:
    """(gain, key) minimising the relative bag-1 fuel error of fuel_bag1 + gain t[column] over
    the grid ``columns`` (key -> column; the gain closed-form per key; the first key on ties)."""
    ok = t["ftp_bag1_mpg"].notna().to_numpy()
    b, f = t[ok], np.asarray(factor, float)[ok]
    m = measured_fuel_l(b["ftp_bag1_mpg"], b["bag1_km"]).to_numpy()
    y = (m - f * b["bag1_fuel_l"].to_numpy()) / m
    best: tuple[float, float, K] = (np.inf, 0.0, next(iter(columns)))
    for key, col in columns.items():
        x = f * b[col].to_numpy() / m
        gain = float(np.sum(x * y) / np.sum(x * x))
        sse = float(np.sum((y - gain * x) ** 2))
        if sse < best[0]:
            best = (sse, gain, key)
    return best[1], best[2]


def fit_cold_start(t: pd.DataFrame, factor: np.ndarray) -> tuple[float, float]:
    """(p, tau) of the warm-up penalty minimising the relative bag-1 fuel error (p closed-form per tau)."""
    p, tau = _fit_bag1_gain(t, factor, {tau: f"cold_int_tau{tau:g}_l" for tau in TAUS_S})
    return p, float(tau)


#: the physical warm-up's grid (shape index, heat capacity [kJ/K/L]); shapes in the order of SHAPES
WARMUP_GRID = tuple((j, c) for j in range(len(SHAPES)) for c in HEAT_CAPACITIES_KJ_PER_K_L)


def fit_cold_start_warmup(t: pd.DataFrame, factor: np.ndarray) -> dict:
    """{a, heat_capacity_kj_per_k_l, shape_index} of the physical warm-up (:mod:`benchkit.fleet.warmup`)
    minimising the relative bag-1 fuel error (a closed-form per grid point)."""
    shapes = list(SHAPES)
    a, (j, c) = _fit_bag1_gain(t, factor, {(j, c): warmup_column(c, shapes[j]) for j, c in WARMUP_GRID})
    return {"a": a, "heat_capacity_kj_per_k_l": float(c), "shape_index": float(j)}


def _cold_extra(t: pd.DataFrame, prm: dict) -> np.ndarray:
    return prm["p"] * t[f"cold_int_tau{prm['tau_s']:g}_l"].to_numpy()


def _warmup_extra(t: pd.DataFrame, prm: dict) -> np.ndarray:
    col = warmup_column(prm["heat_capacity_kj_per_k_l"], list(SHAPES)[int(prm["shape_index"])])
    return prm["a"] * t[col].to_numpy()


def _check_cold(prm: dict) -> None:
    if "p" not in prm:
        raise ValueError("the cold-start penalty p is missing")
    if prm.get("tau_s") not in TAUS_S:
        raise ValueError(f"cold-start tau {prm.get('tau_s')} s is not one of {TAUS_S}")


def _check_warmup(prm: dict) -> None:
    if "a" not in prm:
        raise ValueError("the warm-up penalty a is missing")
    if (int(prm.get("shape_index", -1)), prm.get("heat_capacity_kj_per_k_l")) not in WARMUP_GRID:
        raise ValueError(
            f"warm-up shape index {prm.get('shape_index')} / heat capacity "
            f"{prm.get('heat_capacity_kj_per_k_l')} kJ/K/L is not on the grid "
            f"{list(SHAPES)} x {HEAT_CAPACITIES_KJ_PER_K_L}"
        )


@dataclass(frozen=True)
class Extension:
    """A registered fleet-model extension: attribute columns for the hot factor, and/or a
    bag-1 step fitted after it (``fit_bag1(t, factor) -> params``; ``bag1_extra(t, params)``: the
    per-car extra bag-1 fuel [L] before the factor; ``check(params)`` raises ValueError on a
    record's parameters it cannot use). At most one bag-1 extension per model: they share the
    record's ``cold`` parameters."""

    name: str
    describe: Callable[[dict], str]
    hot_columns: tuple[str, ...] = ()
    fit_bag1: Callable[[pd.DataFrame, np.ndarray], dict] | None = None
    bag1_extra: Callable[[pd.DataFrame, dict], np.ndarray] | None = None
    check: Callable[[dict], None] | None = None
    #: a calibration parameter of the generic car (``benchkit.sim.calibration``) made one
    #: fleet-wide factor, fitted with the hot factor (:mod:`benchkit.fleet.shape`)
    shape_parameter: str | None = None


EXTENSIONS: dict[str, Extension] = {}


def register_extension(ext: Extension) -> Extension:
    """Add ``ext`` to :data:`EXTENSIONS` under its name.

    Parameters
    ----------
    ext : Extension
        The fleet model extension.

    Returns
    -------
    Extension
        ``ext`` itself.
    """
    EXTENSIONS[ext.name] = ext
    return ext


register_extension(
    Extension(
        name="cold_start",
        describe=lambda prm: (
            f"warm-up fuel penalty (1 + {prm['p']:.3f} exp(-t / {prm['tau_s']:g} s)) in the cold-start bag"
        ),
        fit_bag1=lambda t, f: dict(zip(("p", "tau_s"), fit_cold_start(t, f))),
        bag1_extra=_cold_extra,
        check=_check_cold,
    )
)

register_extension(
    Extension(
        name="cold_start_warmup",
        describe=lambda prm: (
            f"physical warm-up fuel penalty (1 + {prm['a']:.3f} w(T)), w "
            f"{list(SHAPES)[int(prm['shape_index'])]} in the engine temperature T, heated by the "
            f"fuel energy, heat capacity {prm['heat_capacity_kj_per_k_l']:g} kJ/K per litre, "
            "in the cold-start bag"
        ),
        fit_bag1=fit_cold_start_warmup,
        bag1_extra=_warmup_extra,
        check=_check_warmup,
    )
)

register_extension(
    Extension(
        name="generic_friction",
        describe=lambda prm: (
            f"the generic engine's friction x {prm['engine_friction_factor']:.2f} (one factor for the fleet)"
        ),
        shape_parameter="engine_friction",
    )
)

#: the extensions that model the cold start (the diagnosis' ``cold_start`` cause): one of them
#: per model, chosen by ``Specification.cold_start``
COLD_START_MODELS = ("cold_start", "cold_start_warmup")


def _attribute_extension(attr: str) -> Extension:
    col, what = ATTRIBUTES[attr]
    return Extension(
        name=attr,
        hot_columns=(col,),
        describe=lambda prm: (
            f"fuel factor log-linear in {col} ({what}): {100 * prm.get('slope_' + col, 0.0):+.2f} % per unit"
        ),
    )


for _a in ATTRIBUTES:
    register_extension(_attribute_extension(_a))


# the fitted model and its fit (benchkit.fleet.fitted), importable from here as before
from benchkit.fleet.fitted import FleetModel, fit_model  # noqa: E402, F401
