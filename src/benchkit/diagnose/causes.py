"""Name the cause (step 3): one statistical model per candidate, HAC errors, Holm correction.

The replayed samples are a time series, so every regression uses heteroskedasticity- and
autocorrelation-consistent (Newey-West) standard errors. The five candidates of the contract:

``road_load``, ``oil_temperature``, ``speed_interpolation``
    the engine-torque residual, on a road-load error referred to the engine (gear x (1, u²):
    rolling and aerodynamic terms; F1 is kept as given, since a third term lets a few test
    speeds be fitted whatever the cause), on the map's loss times (oil - 80 °C), and on the
    difference between the interpolated and the piecewise lookup. These three compete for one
    residual, and a joint fit on a few constant-speed tests cannot tell them apart (the oil runs
    warmer at higher speed, as a road-load error grows with speed). Two filters do:

    1. within the tests: a cause is eligible only if its covariates explain how the residual
       moves *inside* the tests beyond what the other two candidates' covariates explain (each
       test's mean removed, one joint fit of all three; HAC Wald p < ALPHA). Alone, a candidate
       would borrow another's evidence through a shared within-test movement: in a constant-
       speed test a road-load error moves only with the ratio, and the ratio follows the
       throttle, which follows whatever moves the residual (the oil warming);
    2. across the tests: of the eligible causes, the subset (2^3 at most) whose joint fit best
       predicts the torque residual of training tests it was not fitted to (leave one test
       out; squared error of the fuel-rate residual, i.e. the torque residual times the fuel
       map's slope) is selected; none, if fitting nothing predicts best. With one training
       test there is none to leave out: at most one cause, the best in-sample fit.

    Each cause's Wald test and effect come from the joint fit of the selected subset (an
    unselected one: that subset plus itself);
``engine_map``
    the relative fuel residual on (1, T_e / T_top);
``ratio_tracking``
    the log ratio residual on (1, u).

Each candidate's share of the fuel error is what its fitted part costs in fuel (torque residuals
through the fuel map's slope), summed over the samples, over the measured fuel: ``share_pct``
signed over all training tests, ``share_abs_pct`` with each test's part counted by its size (an
effect that raises one condition's fuel and lowers another's is an error in both). p-values are
Holm-corrected over the five; a cause is named only if it is significant (adjusted p < ALPHA),
material (``share_abs_pct`` >= MIN_SHARE_PCT of fuel) and, for the torque causes, selected:
``none`` otherwise, so noise names nothing. ``eligible`` and ``selected`` are None (not
applicable) for ``engine_map`` and ``ratio_tracking``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from itertools import combinations

import numpy as np
import pandas as pd
import statsmodels.api as sm
from scipy import stats

from benchkit.stats import holm

ALPHA = 0.01
MIN_SHARE_PCT = 1.0
MIN_WITHIN = 1e-6  # within-test variation below this share of a covariate's norm is round-off
CAUSES = ("oil_temperature", "ratio_tracking", "speed_interpolation", "engine_map", "road_load")


@dataclass
class CauseTest:
    """One cause test of :func:`test_causes`: its statistic, p-values, fuel share and fitted effect.

    Attributes
    ----------
    cause : str
        The cause tested (one of :data:`CAUSES`).
    statistic : str
        The test, in words (``"Wald, log ratio residual on (1, u)"``).
    p : float
        Its p-value [-].
    p_holm : float
        The p-value Holm-adjusted over the five tests [-].
    share_pct : float
        Share of the measured fuel the cause's fitted part accounts for, signed (+: the car burns
        more) [% of fuel].
    effect : dict
        The fitted effect, the parameters of the cause's extension (``benchkit.diagnose.extensions``).
    share_abs_pct : float
        Each training test's part counted by its size [% of fuel].
    cv_skill : float or None
        Torque causes: leave-one-test-out gain of adding the cause (1 - SSE ratio) [-].
    p_within : float or None
        Torque causes: p-value of its covariates within the tests (test means removed), beyond the
        other torque causes [-].
    selected : bool or None
        Torque causes: in the selected subset; None for ``engine_map`` and ``ratio_tracking``.
    significant : bool
        ``p_holm`` below :data:`ALPHA`.
    material : bool
        ``share_abs_pct`` at least :data:`MIN_SHARE_PCT`.
    """

    cause: str
    statistic: str
    p: float
    p_holm: float
    share_pct: float  # share of the measured fuel the cause's fitted part accounts for (+: the car burns more)
    effect: dict
    share_abs_pct: float = 0.0  # each training test's part by its size [% of fuel]
    cv_skill: float | None = None  # torque causes: leave-one-test-out gain of adding it (1 - SSE ratio)
    p_within: float | None = (
        None  # torque causes: p of its covariates within the tests (means removed), beyond the other two
    )
    #: torque causes: in the selected subset (True / False); None for ``engine_map`` and
    #: ``ratio_tracking``, which are not chosen among (selection applies to the torque causes only)
    selected: bool | None = None
    significant: bool = False
    material: bool = False

    @property
    def eligible(self) -> bool | None:
        """Torque causes: its covariates explain the residual within the tests; None for the others
        (the within-test filter applies to the torque causes only)."""
        return None if self.p_within is None else _eligible(self.p_within)

    def to_dict(self) -> dict:
        return {**asdict(self), "eligible": self.eligible}


def _eligible(p_within: float) -> bool:
    """A torque cause's within-test test passes (see the module docstring, filter 1)."""
    return p_within < ALPHA


def _hac_lags(n: int) -> int:
    return int(max(10, min(200, 4 * (n / 100.0) ** (2 / 9) * 10)))


def _independent(x: np.ndarray, min_unexplained: float = 0.01, ref_norm: np.ndarray | None = None) -> list[int]:
    """Columns of ``x`` with at least ``min_unexplained`` of their norm not explained by the columns
    before them: a training set without variation in a covariate (one constant-speed test, the
    speed only varying by noise) cannot inform it, and its test would rest on noise.

    ``ref_norm`` (per column) is the scale a column is judged against when ``x`` has been
    transformed (test means removed): a column whose remaining norm is below ``MIN_WITHIN`` of
    it has no variation left to speak of (round-off of a constant) and is dropped.
    """
    keep: list[int] = []
    for k in range(x.shape[1]):
        col = x[:, k]
        norm = float(np.linalg.norm(col))
        if norm == 0.0 or (ref_norm is not None and norm < MIN_WITHIN * float(ref_norm[k])):
            continue
        if keep:
            coef, *_ = np.linalg.lstsq(x[:, keep], col, rcond=None)
            col = col - x[:, keep] @ coef
        if float(np.linalg.norm(col)) >= min_unexplained * norm:
            keep.append(k)
    return keep


class _Fit:
    """OLS with HAC errors on the independent columns; dropped columns have coefficient 0."""

    def __init__(self, y: np.ndarray, x: np.ndarray, lags: int, ref_norm: np.ndarray | None = None):
        self.keep = _independent(x, ref_norm=ref_norm)
        self.params = np.zeros(x.shape[1])
        self.fit = sm.OLS(y, x[:, self.keep]).fit(cov_type="HAC", cov_kwds={"maxlags": lags}) if self.keep else None
        if self.fit is not None:
            self.params[self.keep] = self.fit.params

    def wald_p(self, idx: list[int]) -> float:
        """Wald test that the coefficients ``idx`` are all 0, on the HAC covariance (pseudo-inverse,
        degrees of freedom = its rank); 1.0 when none of them is estimable."""
        cols = [self.keep.index(k) for k in idx if k in self.keep]
        if not cols or self.fit is None:
            return 1.0  # nothing estimable: no evidence
        b = np.asarray(self.fit.params)[cols]
        v = np.asarray(self.fit.cov_params())[np.ix_(cols, cols)]
        rank = int(np.linalg.matrix_rank(v, tol=1e-12 * max(float(np.abs(v).max()), 1e-300)))
        if rank == 0:
            return 1.0
        w = float(b @ np.linalg.pinv(v) @ b)
        return float(stats.chi2.sf(w, rank))


TORQUE_COLUMNS = {"road_load": [0, 1], "oil_temperature": [2], "speed_interpolation": [3]}
TORQUE_STATISTICS = {
    "road_load": "Wald, torque residual on gear x (1, u^2)",
    "oil_temperature": "t, torque residual on map loss x (oil - 80 C)",
    "speed_interpolation": "t, torque residual on (interpolated - piecewise loss)",
}


def _torque_effect(cause: str, b: np.ndarray) -> dict:
    if cause == "road_load":
        return {"df0_n": b[0], "df1_n_per_kmh": 0.0, "df2_n_per_kmh2": b[1]}
    if cause == "oil_temperature":
        return {"loss_change_per_k": b[2]}
    return {"weight": b[3]}


def _cv_sse(y: np.ndarray, x: np.ndarray, w: np.ndarray, groups: np.ndarray, cols: list[int]) -> float:
    """Leave-one-test-out squared error of ``y`` predicted from ``x[:, cols]``, weighted by ``w``
    (fuel per N·m); with one test only, the in-sample error."""
    labels = np.unique(groups)
    if not cols:
        return float(np.sum((w * y) ** 2))
    sse = 0.0
    for g in labels:
        out = groups == g
        fit_on = ~out if len(labels) > 1 else out
        xc = x[fit_on][:, cols]
        keep = _independent(xc)
        pred = np.zeros(int(out.sum()))
        if keep:
            b, *_ = np.linalg.lstsq(xc[:, keep], y[fit_on], rcond=None)
            pred = x[out][:, cols][:, keep] @ b
        sse += float(np.sum((w[out] * (y[out] - pred)) ** 2))
    return sse


def _per_test_share(part_lph: np.ndarray, groups: np.ndarray, fuel_total: float) -> tuple[float, float]:
    """(signed, per-test absolute) share [% of fuel] of a fitted fuel part."""
    per = pd.Series(part_lph).groupby(groups).sum()
    return 100.0 * float(per.sum()) / fuel_total, 100.0 * float(per.abs().sum()) / fuel_total


def _torque_design(s: pd.DataFrame, oil_loss: str = "map_loss_nm") -> np.ndarray:
    """The torque causes' covariates (``TORQUE_COLUMNS``): gear x (1, u²), ``oil_loss`` x (oil - 80 °C),
    interpolated - piecewise loss."""
    u, g = s["speed_kmh"].to_numpy(), s["gear_m"].to_numpy()
    return np.column_stack([g, g * u * u, s[oil_loss] * (s["oil_temp_c"] - 80.0), s["interp_minus_piecewise_nm"]])


def no_load_torque_effects(s: pd.DataFrame, causes: list[str]) -> dict[str, dict]:
    """The named torque ``causes``' effects with the oil in the extension's ``no_load`` law,
    loss + k (oil - 80 °C) L0(i, n), fitted jointly on the samples ``s``: the cause test judges
    the oil by the map's whole loss (what tells it apart from the others best), while the oil acts
    on the drag and pump losses, which do not depend on the torque (L0, the map's no-load loss).
    One fit for all of them, so the extensions applied together come from one regression. The
    oil's k [1/K] is ``no_load_change_per_k``; the others' keys are the cause test's."""
    x = _torque_design(s, "map_no_load_loss_nm")
    named = [c for c in TORQUE_COLUMNS if c in causes or c == "oil_temperature"]
    cols = sorted(k for c in named for k in TORQUE_COLUMNS[c])
    b = np.zeros(x.shape[1])
    b[cols], *_ = np.linalg.lstsq(x[:, cols], s["torque_residual_nm"].to_numpy(), rcond=None)
    out = {c: _torque_effect(c, b) for c in named if c != "oil_temperature"}
    out["oil_temperature"] = {"no_load_change_per_k": float(b[TORQUE_COLUMNS["oil_temperature"][0]])}
    return out


def _torque_tests(s: pd.DataFrame, lags: int, fuel_total: float) -> list[CauseTest]:
    x = _torque_design(s)
    y = s["torque_residual_nm"].to_numpy()
    w = s["dfuel_dtorque_lph_per_nm"].to_numpy()
    groups = s["test"].to_numpy()

    def cols_of(causes: list[str]) -> list[int]:
        return sorted(k for c in causes for k in TORQUE_COLUMNS[c])

    # within-test evidence: the cause's covariates must explain how the residual moves inside the
    # tests (test means removed), not only how the tests' means differ, which few tests cannot
    # attribute (the oil runs warmer at higher speed, like a road-load error grows with speed).
    # Judged in one within-test fit of all three, each cause beyond the other two: inside a
    # constant-speed test a road-load error can only move with the ratio (gear), and the ratio
    # follows the throttle, which follows whatever moves the residual (the oil warming), so a
    # test of the road-load columns alone borrows the oil's within-test evidence
    y_in = y - pd.Series(y).groupby(groups).transform("mean").to_numpy()
    x_in = x - pd.DataFrame(x).groupby(groups).transform("mean").to_numpy()
    within = _Fit(y_in, x_in, lags, np.linalg.norm(x, axis=0))
    p_within = {c: within.wald_p(TORQUE_COLUMNS[c]) for c in TORQUE_COLUMNS}
    eligible = [c for c in TORQUE_COLUMNS if _eligible(p_within[c])]
    cv_cache: dict[tuple[int, ...], float] = {}

    def cv(causes: list[str]) -> float:
        """Leave-one-test-out error of the joint fit of ``causes``, each subset computed once."""
        cols = tuple(cols_of(causes))
        if cols not in cv_cache:
            cv_cache[cols] = _cv_sse(y, x, w, groups, list(cols))
        return cv_cache[cols]

    # best subset (2^3 at most) by leave-one-test-out error: causes can need each other (a road-
    # load error and an in-band speed effect each fit the tests' means badly alone), which a
    # forward selection one cause at a time would miss
    # one training test: no test to leave out, and an in-sample error only falls as causes are
    # added, so at most one cause (the one that fits best) is selected
    largest = len(eligible) if len(np.unique(groups)) > 1 else min(1, len(eligible))
    subsets = [list(c) for k in range(largest + 1) for c in combinations(eligible, k)]
    sse = [cv(sub) for sub in subsets]
    selected = subsets[int(np.argmin(sse))]  # ties go to the smaller subset (listed first)
    out = []
    for c in TORQUE_COLUMNS:
        # a selected cause is judged in the model of the selected causes; the others in that
        # model plus themselves
        model = selected if c in selected else selected + [c]
        cols = cols_of(model)
        fit = _Fit(y, x[:, cols], lags)
        b = np.zeros(x.shape[1])
        b[cols] = fit.params
        mine = TORQUE_COLUMNS[c]
        share, share_abs = _per_test_share(w * (x[:, mine] @ b[mine]), groups, fuel_total)
        without = cv([m for m in model if m != c])
        skill = 1.0 - cv(model) / without if without > 0.0 else 0.0
        out.append(
            CauseTest(
                c,
                TORQUE_STATISTICS[c],
                fit.wald_p([cols.index(k) for k in mine]),
                1.0,
                share,
                _torque_effect(c, b),
                share_abs_pct=share_abs,
                cv_skill=float(skill),
                p_within=float(p_within[c]),
                selected=c in selected,
            )
        )
    return out


def _linear_cause(
    cause: str,
    statistic: str,
    y: np.ndarray,
    covariate: np.ndarray,
    names: tuple[str, str],
    fuel_part: Callable[[np.ndarray], np.ndarray],
    lags: int,
    groups: np.ndarray,
    fuel_total: float,
) -> CauseTest:
    """The cause whose residual ``y`` is linear in (1, ``covariate``): Wald test of both coefficients
    (``names`` in the effect); its share of the fuel is ``fuel_part`` [L/h] of the fitted residual."""
    x = np.column_stack([np.ones_like(covariate), covariate])  # (add_constant skips a constant covariate)
    fit = _Fit(y, x, lags)
    share, share_abs = _per_test_share(fuel_part(x @ fit.params), groups, fuel_total)
    effect = {names[0]: fit.params[0], names[1]: fit.params[1]}
    return CauseTest(cause, statistic, fit.wald_p([0, 1]), 1.0, share, effect, share_abs_pct=share_abs)


def test_causes(s: pd.DataFrame, torque_top_nm: float) -> list[CauseTest]:
    """The five tests on the replayed samples ``s`` (see module docstring)."""
    lags = _hac_lags(len(s))
    fuel_total = float(s["fuel_rate_lph"].sum())
    groups = s["test"].to_numpy()
    out = _torque_tests(s, lags, fuel_total)
    fuel_model = s["fuel_model_lph"].to_numpy()
    at_model_ratio = (s["fuel_model_lph"] - s["fuel_at_model_ratio_lph"]).to_numpy()
    for cause, statistic, column, covariate, names, fuel_part in (
        (
            "engine_map",
            "Wald, relative fuel residual on (1, load)",
            "fuel_residual_rel",
            s["engine_torque_nm"].to_numpy() / torque_top_nm,
            ("bias", "bias_per_load"),
            lambda fitted: fuel_model * fitted,
        ),
        (
            "ratio_tracking",
            "Wald, log ratio residual on (1, u)",
            "ratio_residual_log",
            s["speed_kmh"].to_numpy(),
            ("log_ratio_bias", "log_ratio_per_kmh"),
            lambda fitted: at_model_ratio,
        ),
    ):
        y = s[column].to_numpy()
        out.append(_linear_cause(cause, statistic, y, covariate, names, fuel_part, lags, groups, fuel_total))
    adj = holm([c.p for c in out])
    for c, a in zip(out, adj):
        c.p_holm = float(a)
        c.significant = bool(a < ALPHA)
        c.material = bool(c.share_abs_pct >= MIN_SHARE_PCT)
        c.effect = {k: float(v) for k, v in c.effect.items()}
    return out


def name_cause(tests: list[CauseTest]) -> list[CauseTest]:
    """The named causes, largest share first (empty: ``none``)."""
    return sorted(
        (c for c in tests if c.significant and c.material and c.selected is not False), key=lambda c: -c.share_abs_pct
    )
