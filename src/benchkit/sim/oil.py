"""CVT oil temperature during a drive: a lumped thermal model (state per step).

The paper's bench map was measured at 80 ± 2 °C while the car's oil ran 69..109 °C; with an
oil model a forecast can carry the temperature and a temperature-dependent loss
(``Driveline.oil_loss_per_k``). One lumped mass of oil and steel:

    C dθ/dt = P_cvt_loss + P_converter_slip + G_w (θ_coolant - θ) - G_a(θ, u) (θ - θ_ambient)

with the CVT's loss power and the open converter's slip power (T_pump ω_pump - T_turbine
ω_turbine; the converter runs in the same fluid) heating it, the engine-coolant warmer pulling it
towards the coolant temperature, and the cooler to ambient (its conductance rising above the
thermostat, plus the air stream's share g_u u with the vehicle speed u; 0 by default).
``fit_thermal_oil`` (``benchkit.diagnose.oil_fit``) fits C and the cooling to logged oil traces.
"""

from __future__ import annotations

from dataclasses import dataclass

from benchkit.jit import python
from benchkit.sim import physics


@dataclass(frozen=True)
class ThermalOil:
    """Lumped oil-temperature model; parameters in SI units with the unit in the name."""

    initial_c: float = 69.0
    heat_capacity_j_per_k: float = 15_000.0  # ~7 L of CVT fluid plus the wetted steel
    warmer_w_per_k: float = 25.0  # engine-coolant warmer
    coolant_c: float = 90.0
    cooler_w_per_k: float = 20.0  # case and cooler to ambient, below the thermostat
    cooler_open_w_per_k: float = 60.0  # ... and with the cooler thermostat open
    thermostat_c: float = 100.0
    ambient_c: float = 25.0
    cooler_w_per_k_per_kmh: float = 0.0  # the air stream's share of the cooling, per km/h of vehicle speed

    def step(self, oil_c: float, cvt_loss_w: float, dt_s: float, speed_kmh: float = 0.0) -> float:
        """Oil temperature [°C] after ``dt_s`` with ``cvt_loss_w`` [W] of CVT loss heat at vehicle
        speed ``speed_kmh`` [km/h] (explicit)."""
        return float(
            python(physics.oil_step_c)(
                float(oil_c),
                float(cvt_loss_w),
                float(dt_s),
                self.heat_capacity_j_per_k,
                self.warmer_w_per_k,
                self.coolant_c,
                self.cooler_w_per_k,
                self.cooler_open_w_per_k,
                self.thermostat_c,
                self.ambient_c,
                self.cooler_w_per_k_per_kmh,
                float(speed_kmh),
            )
        )
