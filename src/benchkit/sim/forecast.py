"""Forecast orchestration: conditions, the map's bounds carried into the fuel, the paper's tables.

One forecast runs the forward model three times with the same ratio schedule: with the mean
map, and with the lower- and upper-bound maps (``MapLookup(bound=...)``), so the map's
uncertainty appears as a fuel range beside the mean figure.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import TypedDict

from benchkit.sim.cycles import get_cycle
from benchkit.sim.loop import SimResult, simulate
from benchkit.sim.model import CvtLoss, Driveline

#: drum tests and the paper's simulation (Tables 4 and 5, docs/paper-readings.md) [L/100 km]; condition,
#: mode, phase of the cycle run (UDC/EUDC are bags of the NEDC run), drum, paper's simulation
PAPER_TABLE = [
    ("nedc", "driver", None, 7.18, 7.324),
    ("udc", "driver", ("nedc", "udc"), 9.05, 9.421),
    ("eudc", "driver", ("nedc", "eudc"), 6.06, 6.100),
    ("hwfet", "driver", None, 5.17, 5.005),
    ("const60", "cruise", None, 4.38, 4.195),
    ("const60", "driver", None, 4.18, 4.195),
    ("const90", "cruise", None, 5.10, 4.893),
    ("const90", "driver", None, 5.06, 4.893),
    ("const120", "cruise", None, 6.81, 7.096),
    ("const120", "driver", None, 6.73, 7.096),
]

#: the condition ``paper_table`` calibrates the one fuel-map factor on (``benchkit forecast --all``)
CALIBRATE_ON = ("const90", "cruise")


def paper_drum_l_per_100km(condition: str, mode: str) -> float | None:
    """The paper's drum measurement of its car (Tables 4-5) for a whole-cycle condition, or None."""
    return next((drum for c, m, phase, drum, _ in PAPER_TABLE if (c, m) == (condition, mode) and phase is None), None)


@dataclass
class Forecast:
    """A condition's forecast: the mean-map run and the fuel range of the bound maps."""

    result: SimResult
    l_per_100km_low: float
    l_per_100km_high: float
    phases_low: dict[str, float]
    phases_high: dict[str, float]

    def summary(self) -> dict:
        d = self.result.summary()
        d.update(
            {
                "l_per_100km_range": [self.l_per_100km_low, self.l_per_100km_high],
                "phases_l_per_100km_range": {k: [self.phases_low[k], self.phases_high[k]] for k in self.phases_low},
            }
        )
        return d


class PaperTableRow(TypedDict):
    """One condition of :func:`paper_table` [L/100 km, %]."""

    condition: str
    mode: str
    drum_l_per_100km: float
    paper_sim_l_per_100km: float
    paper_error_pct: float
    benchkit_l_per_100km: float
    benchkit_range_l_per_100km: list[float]
    benchkit_error_pct: float
    calibrated_here: bool
    trace_within_tolerance: float  # a bool, kept in SimResult.trace among its floats


def with_fuel_scale(dl: Driveline, scale: float) -> Driveline:
    """The driveline with its fuel map multiplied by ``scale`` (the one calibration scalar)."""
    eng = replace(dl.engine, fuel_g_per_s=[[z * scale for z in row] for row in dl.engine.fuel_g_per_s])
    return replace(dl, engine=eng, notes={**dl.notes, "fuel_scale": scale})


def forecast(
    dl: Driveline, condition: str, mode: str, lower_loss: CvtLoss, upper_loss: CvtLoss, dt_s: float = 0.1
) -> Forecast:
    """Forecast ``condition`` in ``mode`` with the mean map and both bound maps.

    ``lower_loss`` / ``upper_loss``: the lookups of the lower- and upper-bound loss maps. Less
    loss, less fuel: the low end of the range comes from the lower-bound map.
    """
    cycle = get_cycle(condition)
    mean = simulate(dl, cycle, mode, dt_s)
    low = simulate(replace(dl, cvt_loss=lower_loss), cycle, mode, dt_s)
    high = simulate(replace(dl, cvt_loss=upper_loss), cycle, mode, dt_s)
    return Forecast(mean, low.l_per_100km, high.l_per_100km, low.phases, high.phases)


def paper_table(
    dl: Driveline, lower_loss: CvtLoss, upper_loss: CvtLoss, *, calibrate_on: tuple[str, str] | None, dt_s: float = 0.1
) -> dict:
    """Every condition of Tables 4 and 5: drum, paper's simulation, benchkit, both errors.

    With ``calibrate_on = (condition, mode)`` one scalar, the fuel-map factor, is fitted so that
    condition matches its drum value; every other condition is reported with that factor and
    is *not* fitted. Errors are |sim - drum| / drum, as in the paper.
    """
    scale = 1.0
    if calibrate_on is not None:
        row = next(r for r in PAPER_TABLE if (r[0], r[1]) == calibrate_on)
        base = simulate(dl, get_cycle(row[0]), row[1], dt_s).l_per_100km
        scale = row[3] / base
        dl = with_fuel_scale(dl, scale)
    runs: dict[tuple[str, str], Forecast] = {}
    rows: list[PaperTableRow] = []
    for cond, mode, phase, drum, paper in PAPER_TABLE:
        key = (phase[0], mode) if phase else (cond, mode)
        if key not in runs:
            runs[key] = forecast(dl, key[0], mode, lower_loss, upper_loss, dt_s)
        f = runs[key]
        if phase:
            value = f.result.phases[phase[1]]
            rng = (f.phases_low[phase[1]], f.phases_high[phase[1]])
        else:
            value, rng = f.result.l_per_100km, (f.l_per_100km_low, f.l_per_100km_high)
        rows.append(
            {
                "condition": cond,
                "mode": mode,
                "drum_l_per_100km": drum,
                "paper_sim_l_per_100km": paper,
                "paper_error_pct": 100 * abs(paper - drum) / drum,
                "benchkit_l_per_100km": value,
                "benchkit_range_l_per_100km": list(rng),
                "benchkit_error_pct": 100 * abs(value - drum) / drum,
                "calibrated_here": calibrate_on == (cond, mode),
                "trace_within_tolerance": f.result.trace["within_tolerance"],
            }
        )
    fitted = [r for r in rows if not r["calibrated_here"]]
    return {
        "rows": rows,
        "fuel_scale": scale,
        "calibrated_on": list(calibrate_on) if calibrate_on else None,
        "max_error_pct_uncalibrated_conditions": max(r["benchkit_error_pct"] for r in fitted),
        "mean_error_pct_uncalibrated_conditions": sum(r["benchkit_error_pct"] for r in fitted) / len(fitted),
    }
