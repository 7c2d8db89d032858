"""A fitted fleet model (:class:`FleetModel`), its record, and its fit (:func:`fit_model`);
the model's form is in :mod:`benchkit.fleet.models`."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from benchkit.fleet.models import (
    EXTENSIONS,
    FUEL_ESTIMATORS,
    MODEL_FORMAT,
    HotFactor,
    Prediction,
    fit_hot_factor,
    predicted_fuels,
    prediction_from_fuels,
)


@dataclass
class FleetModel:
    """A fitted fleet model: the hot factor and the bag-1 parameters of its extensions."""

    extensions: tuple[str, ...]
    hot: HotFactor
    cold: dict = field(default_factory=dict)
    estimator: str = "huber"  # how ``hot`` was fitted (a record of it; predicting does not need it)
    #: bounds of the model's held-out residuals (``benchkit.fleet.intervals.model_interval``), or None
    interval: dict | None = None
    #: fleet-wide factors of the generic car's calibration parameters (:mod:`benchkit.fleet.shape`)
    shape: dict = field(default_factory=dict)
    #: the per-car calibration the model was judged with (``benchkit.fleet.calibration``), or None
    calibration: dict | None = None

    @property
    def params(self) -> dict:
        out = {"fuel_factor": float(np.exp(self.hot.b0))}
        out.update({f"slope_{c}": b for c, b in self.hot.slopes.items()})
        out.update(self.cold)
        out.update({f"{k}_factor": float(v) for k, v in self.shape.items()})
        return out

    def fuels(self, t: pd.DataFrame) -> dict[str, np.ndarray]:
        """Per-car forecast fuel [L] of each of :data:`FUELS` (the model's factors and terms)."""
        from benchkit.fleet.shape import shaped

        ts = shaped(t, self.shape)
        extra = np.zeros(len(t))
        for e in self.extensions:
            step = EXTENSIONS[e].bag1_extra
            if step is not None:
                extra = extra + step(ts, self.cold)
        return predicted_fuels(ts, self.hot.factor(ts), extra)

    def predict(self, t: pd.DataFrame) -> Prediction:
        return prediction_from_fuels(t, self.fuels(t))

    def describe(self) -> str:
        return "; ".join(EXTENSIONS[e].describe(self.params) for e in self.extensions)

    def to_dict(self) -> dict:
        """A JSON-ready record that :meth:`from_dict` reads back (``analysis.json``'s ``model``)."""
        from benchkit.fleet.intervals import interval_record_json

        return {
            "format": MODEL_FORMAT,
            "extensions": list(self.extensions),
            "b0": self.hot.b0,
            "slopes": dict(self.hot.slopes),
            "x0": dict(self.hot.x0),
            "cold": dict(self.cold),
            "estimator": self.estimator,
            **({"shape": dict(self.shape)} if self.shape else {}),
            **({"interval": interval_record_json(self.interval)} if self.interval is not None else {}),
            **({"calibration": self.calibration} if self.calibration is not None else {}),
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "") -> "FleetModel":
        """The model of a :meth:`to_dict` record; ValueError naming the key at fault (``where``:
        the record's own key in its file, e.g. ``model.``) and what was expected."""
        from benchkit.fleet.calibration import read_calibration_record
        from benchkit.fleet.intervals import read_interval_record

        d = record_object(d, where.removesuffix(".") or "(top level)", "a fleet model record (an object)")
        if d.get("format") != MODEL_FORMAT:
            raise record_problem(where + "format", f"{MODEL_FORMAT!r} (a fleet model record)", d.get("format"))
        names = record_get(d, "extensions", where, "a list of extension names")
        if not isinstance(names, list) or not all(isinstance(e, str) for e in names):
            raise record_problem(where + "extensions", "a list of extension names", names)
        exts = tuple(names)
        unknown = [e for e in exts if e not in EXTENSIONS]
        if unknown:
            raise ValueError(f"key '{where}extensions': unknown extension(s) {unknown}; known: {sorted(EXTENSIONS)}")
        slopes, x0 = record_numbers(d, "slopes", where), record_numbers(d, "x0", where)
        columns = {c for e in exts for c in EXTENSIONS[e].hot_columns}
        if set(slopes) != set(x0) or not set(slopes) <= columns:
            raise ValueError(
                f"key '{where}slopes' / '{where}x0': expected the same columns, each of {sorted(columns)} "
                f"(the extensions' attributes), found {sorted(slopes)} / {sorted(x0)}"
            )
        cold = record_numbers(d, "cold", where)
        bag1 = [EXTENSIONS[e] for e in exts if EXTENSIONS[e].fit_bag1 is not None]
        if len(bag1) > 1:
            raise ValueError(f"key '{where}extensions': more than one cold-start extension: {[e.name for e in bag1]}")
        try:
            for e in bag1:
                if e.check is not None:
                    e.check(cold)
        except ValueError as exc:
            raise ValueError(f"key '{where}cold': {exc}") from None
        estimator = d.get("estimator", "huber")
        if not isinstance(estimator, str) or estimator not in FUEL_ESTIMATORS:
            raise record_problem(where + "estimator", f"one of {sorted(FUEL_ESTIMATORS)}", estimator)
        interval = read_interval_record(d.get("interval"), where + "interval")
        shape = _read_shape(d.get("shape", {}), exts, where + "shape")
        calibration = read_calibration_record(d.get("calibration"), where + "calibration")
        hot = HotFactor(record_number(d, "b0", where), slopes, x0)
        return cls(exts, hot, cold, str(estimator), interval, shape=shape, calibration=calibration)


def _read_shape(rec, exts: tuple[str, ...], key: str = "shape") -> dict[str, float]:
    """The ``shape`` of a model record: one positive factor per shape extension of ``exts``."""
    want = sorted({str(EXTENSIONS[e].shape_parameter) for e in exts if EXTENSIONS[e].shape_parameter})
    expected = f"a positive factor for each of {want}, nothing else"
    obj = record_object(rec, key, expected)
    shape = {str(k): record_number(obj, k, key + ".") for k in obj}
    if sorted(shape) != want or not all(v > 0 for v in shape.values()):
        raise record_problem(key, expected, rec)
    return shape


# --- reading a record back: a user's file (``--model-from``), so every key is checked ------------


def record_problem(key: str, expected: str, value=None, missing: bool = False) -> ValueError:
    """The error of one key of a model record: ``key '<key>': expected <expected>, found <value>``
    (or ``it is missing``); the command adds the file (:class:`benchkit.io.errors.InputError`)."""
    if missing:
        found = "it is missing"
    elif isinstance(value, (dict, list)):
        found = f"found {'an object' if isinstance(value, dict) else f'a list of {len(value)}'}: {value!r:.80}"
    else:
        found = f"found {'null' if value is None else repr(value)}"
    return ValueError(f"key '{key}': expected {expected}, {found}")


def is_number(value) -> bool:
    """A finite JSON number (not a boolean)."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and bool(np.isfinite(value))


def record_get(rec: dict, name: str, where: str, expected: str):
    """``rec[name]``, or a :func:`record_problem` naming ``<where><name>`` where it is absent."""
    if name not in rec:
        raise record_problem(where + name, expected, missing=True)
    return rec[name]


def record_object(value, key: str, expected: str = "an object") -> dict:
    """``value`` if it is a JSON object, else a :func:`record_problem`."""
    if not isinstance(value, dict):
        raise record_problem(key, expected, value)
    return value


def record_number(rec: dict, name: str, where: str) -> float:
    """The finite number ``rec[name]``."""
    v = record_get(rec, name, where, "a finite number")
    if not is_number(v):
        raise record_problem(where + name, "a finite number", v)
    return float(v)


def record_numbers(rec: dict, name: str, where: str) -> dict[str, float]:
    """The object ``rec[name]`` of finite numbers ({name: number})."""
    expected = "an object of finite numbers"
    v = record_object(record_get(rec, name, where, expected), where + name, expected)
    return {str(k): record_number(v, k, f"{where}{name}.") for k in v}


def record_bounds(value, key: str) -> tuple[float, float]:
    """A pair [lower, upper] of residual bounds, null for an unbounded side (-inf / +inf), ordered."""
    expected = "[lower, upper]: two numbers (null for an unbounded side), lower <= upper"
    if not (isinstance(value, list) and len(value) == 2 and all(x is None or is_number(x) for x in value)):
        raise record_problem(key, expected, value)
    lo = -np.inf if value[0] is None else float(value[0])
    hi = np.inf if value[1] is None else float(value[1])
    if not lo <= hi:
        raise record_problem(key, expected, value)
    return lo, hi


def record_level(rec: dict, where: str) -> float:
    """The interval level ``rec['level']``: a number in (0, 1)."""
    v = record_get(rec, "level", where, "a number in (0, 1)")
    if not (is_number(v) and 0.0 < v < 1.0):
        raise record_problem(where + "level", "a number in (0, 1)", v)
    return float(v)


def fit_model(t: pd.DataFrame, extensions: tuple[str, ...] = (), estimator: str = "huber") -> FleetModel:
    """Fit the baseline with ``extensions`` (registered names) on the cars of ``t``; the hot
    factor by ``estimator`` (:data:`FUEL_ESTIMATORS`). A shape extension's fleet-wide factor is
    fitted first, with the hot factor (:func:`benchkit.fleet.shape.fit_shape`), and the rest on
    the stored fuels at that factor."""
    from benchkit.fleet.shape import fit_shape, shaped

    exts = [EXTENSIONS[e] for e in extensions]
    if sum(e.fit_bag1 is not None for e in exts) > 1:
        raise ValueError(f"more than one cold-start extension in {extensions}: they share the bag-1 parameters")
    shape = {e.shape_parameter: fit_shape(t, e.shape_parameter, estimator) for e in exts if e.shape_parameter}
    ts = shaped(t, shape)
    hot = fit_hot_factor(ts, tuple(c for e in exts for c in e.hot_columns), estimator)
    cold: dict = {}
    for e in exts:
        if e.fit_bag1 is not None:
            cold.update(e.fit_bag1(ts, hot.factor(ts)))
    return FleetModel(tuple(extensions), hot, cold, estimator, shape=shape)
