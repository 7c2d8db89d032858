"""Truth models of CVT loss for the virtual rig.

Each truth gives the *power* efficiency of the unit under test (CVT + intermediate gears +
final drive), including belt slip, so its input-referred torque loss
``T_in (1 - eta)`` is what Eq. 39 with the measured ratio recovers (``docs/paper-readings.md``).

Registered truths:

``paper``
    A physical loss model tuned so the 2000 r/min map looks like the paper's (62..92 %, best at
    ratios 0.7..1.05 and high torque): viscous drag of the primary and secondary pulley sets
    (grows with speed and with oil viscosity, secondary drag referred to the input grows at
    overdrive), an oil pump whose torque follows the line pressure (base pressure plus clamping
    pressure proportional to input torque), torque-proportional belt losses that are least near
    ratio 0.85, gear-mesh losses, and a small torque-dependent belt slip.
``paper-low-pressure``
    The same unit with a lower line pressure (a second design, for comparisons of two maps).
``subaru``
    Replays the measured Subaru Justy ECVT efficiency map (NREL ADVISOR), interpolated linearly
    in torque-loss space on its grid and held constant beyond it. It has no temperature model.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from typing import Callable, Protocol

import numpy as np

from benchkit.virtual.oil import kinematic_viscosity_mm2s


class CvtTruth(Protocol):
    """A virtual rig's CVT (an entry of :data:`TRUTHS`): its name and its power efficiency.

    ``efficiency`` takes ratio [-], input speed [r/min], input torque [N·m] and oil temperature
    [°C] (arrays broadcast) and returns output power over input power [-], the efficiency a bench
    measures (Eq. 42 with the measured ratio, ``docs/paper-readings.md``).

    Attributes
    ----------
    name : str
        The truth's registry key.

    References
    ----------
    The paper's Eq. 42 (the efficiency the reducer computes from the measured torques and speeds).
    """

    name: str

    def efficiency(self, ratio, input_speed_rpm, input_torque_nm, oil_temp_c):
        """Power efficiency [-] at the given conditions (arrays broadcast)."""


TRUTHS: dict[str, Callable[[], CvtTruth]] = {}


def register_truth(name: str):
    """A decorator registering a truth factory as ``name`` in :data:`TRUTHS`.

    Parameters
    ----------
    name : str
        The registry key (``sample --truth``, ``DrumConfig.cvt``).

    Returns
    -------
    callable
        The decorator; it returns the factory unchanged.
    """

    def deco(factory):
        TRUTHS[name] = factory
        return factory

    return deco


def get_truth(name: str, **params: float) -> CvtTruth:
    """The registered truth ``name``, built with ``params`` (a truth's own fields, e.g. the paper
    truth's ``drag_primary_nm``); ValueError for an unknown truth or parameter."""
    try:
        factory = TRUTHS[name]
    except KeyError:
        raise ValueError(f"unknown truth '{name}'; choose one of {sorted(TRUTHS)}") from None
    try:
        return factory(**params)
    except TypeError:
        raise ValueError(f"truth '{name}' has no parameter(s) {', '.join(sorted(params))}") from None


def torque_loss_nm(truth: CvtTruth, ratio, input_speed_rpm, input_torque_nm, oil_temp_c):
    """Input-referred torque loss [N·m] = T_in (1 - eta) (Eq. 42 rearranged)."""
    t = np.asarray(input_torque_nm, dtype=float)
    return t * (1.0 - truth.efficiency(ratio, input_speed_rpm, t, oil_temp_c))


@register_truth("paper")
@dataclass(frozen=True)
class PaperLikeTruth:
    """Physical, paper-like CVT loss model (see module docstring)."""

    name: str = "paper"
    ref_oil_temp_c: float = 80.0
    drag_primary_nm: float = 1.9  # primary pulley set drag at 1000 r/min, 80 °C [N·m]
    drag_secondary_nm: float = 0.36  # secondary set drag at 1000 r/min of its own [N·m]
    drag_speed_exponent: float = 0.5
    pump_displacement_m3: float = 8e-6  # per revolution of the input shaft
    pump_base_pressure_pa: float = 8e5
    pump_pressure_per_nm_pa: float = 8.5e3  # clamping pressure per N·m of input torque at i = 1
    belt_loss_min: float = 0.025  # torque fraction lost in the belt at its best ratio
    belt_loss_curvature: float = 0.03
    belt_best_ratio: float = 0.85
    gear_loss: float = 0.015  # intermediate gears + final drive, fraction of torque
    slip_base: float = 0.002
    slip_per_nm: float = 2e-5

    def efficiency(self, ratio, input_speed_rpm, input_torque_nm, oil_temp_c):
        i = np.asarray(ratio, dtype=float)
        n = np.maximum(np.asarray(input_speed_rpm, dtype=float), 0.0)
        t = np.asarray(input_torque_nm, dtype=float)
        visc = kinematic_viscosity_mm2s(oil_temp_c) / kinematic_viscosity_mm2s(self.ref_oil_temp_c)
        k = self.drag_speed_exponent
        drag = np.sqrt(visc) * (
            self.drag_primary_nm * (n / 1000.0) ** k
            + self.drag_secondary_nm * (n / i / 1000.0) ** k / i  # secondary drag referred to input
        )
        pressure = self.pump_base_pressure_pa * visc**0.2 + self.pump_pressure_per_nm_pa * np.abs(t) * np.sqrt(i)
        pump = self.pump_displacement_m3 * pressure / (2 * np.pi) * (1.0 + 0.05 * n / 1000.0)
        belt = self.belt_loss_min + self.belt_loss_curvature * np.log(i / self.belt_best_ratio) ** 2
        torque_eff = 1.0 - (drag + pump) / np.abs(t) - belt - self.gear_loss
        slip = self.slip_base + self.slip_per_nm * np.abs(t)
        return torque_eff * (1.0 - slip)


@register_truth("paper-low-pressure")
def _low_pressure() -> PaperLikeTruth:
    """The ``paper`` unit with a lower line pressure (base 6 bar instead of 8, clamping 7 kPa per
    N·m instead of 8.5): a second design of the same CVT, to compare two maps on one car."""
    return PaperLikeTruth(name="paper-low-pressure", pump_base_pressure_pa=6e5, pump_pressure_per_nm_pa=7.0e3)


@register_truth("subaru")
class SubaruTruth:
    """Measured Subaru Justy ECVT efficiency (see ``benchkit/data/PROVENANCE.md``)."""

    name = "subaru"
    final_drive_ratio = 5.83

    def __init__(self):
        import pandas as pd
        from scipy.interpolate import RegularGridInterpolator

        with resources.files("benchkit.data").joinpath("subaru_justy_ecvt_efficiency.csv").open() as fh:
            df = pd.read_csv(fh)
        self.ratios = np.sort(df["cvt_pulley_ratio"].unique())
        self.speeds = np.sort(df["input_speed_rpm"].unique()).astype(float)
        self.torques = np.sort(df["input_torque_nm"].unique())
        grid = df.pivot_table(
            index=["cvt_pulley_ratio", "input_speed_rpm"], columns="input_torque_nm", values="efficiency"
        ).to_numpy()
        eff = grid.reshape(len(self.ratios), len(self.speeds), len(self.torques))
        loss = self.torques[None, None, :] * (1.0 - eff)
        self._interp = RegularGridInterpolator((self.ratios, self.speeds, self.torques), loss)

    def efficiency(self, ratio, input_speed_rpm, input_torque_nm, oil_temp_c):
        i, n, t = np.broadcast_arrays(
            np.asarray(ratio, float), np.asarray(input_speed_rpm, float), np.asarray(input_torque_nm, float)
        )
        pts = np.stack(
            [
                np.clip(i, self.ratios[0], self.ratios[-1]),
                np.clip(n, self.speeds[0], self.speeds[-1]),
                np.clip(t, self.torques[0], self.torques[-1]),
            ],
            axis=-1,
        )
        loss = self._interp(pts.reshape(-1, 3)).reshape(i.shape)
        return 1.0 - loss / t
