"""A physical engine warm-up for the cold-start bag: a lumped thermal state driven by the fuel energy.

The engine (block, oil and coolant as one lump) starts at the soak temperature and is heated by a
fixed share of the fuel power; it loses heat to the cell air:

    C dT/dt = q_heat P_fuel(t) - h (T - T_amb),   T(0) = T_amb,   T <= T_warm (thermostat)
    C = c_l V_d,  h = h_l V_d                       (both scale with the displacement V_d [L])

and the cold engine burns more than the warm one at the same operating point, by a fleet-wide
factor on the warm fuel rate:

    rate_cold(t) = rate(t) (1 + a w(T(t))),         w(T_amb) = 1, w(T_warm) = 0

with ``w`` one of :data:`SHAPES`: ``linear`` in temperature (mixture enrichment, which engine
control units schedule over coolant temperature) or ``viscosity`` (friction, which follows the
oil viscosity: w = ((nu(T) / nu_warm)^n - 1) / ((nu(T_amb) / nu_warm)^n - 1)). The extra fuel of
bag 1 is then a J(c_l, shape) with J = int_bag1 rate(t) w(T(t)) dt [L], computed per car from its
simulated bag-1 fuel-rate series (:func:`warmup_integral`, stored by :mod:`benchkit.fleet.run`
for a grid of c_l and both shapes); ``a`` is closed-form per grid point, and (a, c_l, shape) are
fitted fleet-wide on training cars, never per car (``benchkit.fleet.models``). Only q_heat / c_l
enters the heating, so q_heat is fixed and the grid is over c_l.

The form is the lumped-capacity warm-up of the engine warm-up literature, reduced to one node:
Shayler, Christian and Ma (1993), "A model for the investigation of temperature, heat flow and
friction characteristics during engine warm-up", SAE 931153; Kaplan and Heywood (1991),
"Modeling the spark ignition engine warm-up process to predict component temperatures and
hydrocarbon emissions", SAE 910302; friction scaling with oil viscosity to a power as in
Shayler, Leong and Murphy (2005), "Contributions to engine friction during cold, low-speed
running and the dependence on oil viscosity", SAE 2005-01-1654; the share of fuel energy into
the coolant and oil at part load (about 30 %) from Heywood (1988), *Internal Combustion Engine
Fundamentals*, ch. 12. The oil viscosity is an Andrade law fitted to a 5W-30-like ratio of about
12 between 20 and 90 °C.
"""

from __future__ import annotations

import numpy as np

#: the FTP's soak and test temperature is 20..30 °C (40 CFR 86.130); benchkit takes 23 °C
T_AMBIENT_C = 23.0
T_WARM_C = 90.0  # thermostat opening: a warm engine
Q_HEAT = 0.30  # share of the fuel power heating the engine lump at part load (Heywood 1988, ch. 12)
H_W_PER_K_L = 20.0  # heat loss to the cell air per litre of displacement, thermostat closed [W/K/L]
#: the grid of the lump's heat capacity per litre of displacement [kJ/K/L]: warm-up times on the
#: FTP's first bag from about 1 to 20 minutes for a 2 L engine
HEAT_CAPACITIES_KJ_PER_K_L = (3.0, 5.0, 8.0, 12.0, 18.0, 25.0, 35.0, 50.0, 70.0, 100.0)
VISCOSITY_B_K = 3779.0  # Andrade nu ~ exp(B / T): nu(20 °C) / nu(90 °C) = 12, a 5W-30-like oil
FRICTION_VISCOSITY_EXPONENT = 0.3  # friction ~ nu^n (Shayler et al. 2005: n about 0.2..0.35)


def _linear(t_c: np.ndarray) -> np.ndarray:
    return np.clip((T_WARM_C - t_c) / (T_WARM_C - T_AMBIENT_C), 0.0, 1.0)


def _viscosity(t_c: np.ndarray) -> np.ndarray:
    def ratio(x):  # (nu(x) / nu(T_warm))^n
        return np.exp(FRICTION_VISCOSITY_EXPONENT * VISCOSITY_B_K * (1.0 / (x + 273.15) - 1.0 / (T_WARM_C + 273.15)))

    return np.clip((ratio(np.minimum(t_c, T_WARM_C)) - 1.0) / (ratio(T_AMBIENT_C) - 1.0), 0.0, 1.0)


#: how the cold penalty falls with the engine temperature: name -> w(T [°C]) in [0, 1]
SHAPES = {"linear": _linear, "viscosity": _viscosity}


def warmup_column(heat_capacity_kj_per_k_l: float, shape: str) -> str:
    """The fleet table's column of the warm-up integral J [L] at one grid point."""
    return f"warmup_{shape}_c{heat_capacity_kj_per_k_l:g}_l"


def engine_temperature_c(
    time_s,
    fuel_rate_lph,
    displacement_l: float,
    heat_capacity_kj_per_k_l,
    fuel_density_kg_per_l: float,
    lhv_j_per_g: float,
) -> np.ndarray:
    """T(t) [°C] of the lumped engine along a fuel-rate series (module docstring; explicit Euler
    on the series' own steps, capped at the thermostat temperature): shape (steps,) for one heat
    capacity [kJ/K/L], (steps, m) for m of them."""
    t = np.asarray(time_s, float)
    rate = np.asarray(fuel_rate_lph, float)
    c_l = np.asarray(heat_capacity_kj_per_k_l, float)
    if not displacement_l > 0 or not np.all(c_l > 0):
        raise ValueError("displacement and heat capacity must be > 0")
    power_w = rate / 3600.0 * fuel_density_kg_per_l * 1000.0 * lhv_j_per_g  # L/h -> g/s -> W
    c_j_per_k = np.atleast_1d(c_l) * 1000.0 * displacement_l
    h_w_per_k = H_W_PER_K_L * displacement_l
    temp = np.empty((len(t), c_j_per_k.size))
    temp[:1] = T_AMBIENT_C
    dt = np.diff(t)
    for k in range(len(dt)):
        heat = Q_HEAT * power_w[k] - h_w_per_k * (temp[k] - T_AMBIENT_C)
        temp[k + 1] = np.minimum(temp[k] + dt[k] * heat / c_j_per_k, T_WARM_C)
    return temp if c_l.ndim else temp[:, 0]


def warmup_integrals(
    time_s, fuel_rate_lph, displacement_l: float, fuel_density_kg_per_l: float, lhv_j_per_g: float
) -> dict[str, float]:
    """J = int rate(t) w(T(t)) dt [L] over the series (time from the cold start [s], rate [L/h])
    for every heat capacity of the grid and every shape, keyed by :func:`warmup_column`."""
    t = np.asarray(time_s, float)
    rate_l_per_s = np.asarray(fuel_rate_lph, float) / 3600.0
    temp = engine_temperature_c(
        t, fuel_rate_lph, displacement_l, HEAT_CAPACITIES_KJ_PER_K_L, fuel_density_kg_per_l, lhv_j_per_g
    )
    return {
        warmup_column(c, shape): float(np.trapezoid(rate_l_per_s * w(temp[:, j]), t))
        for shape, w in SHAPES.items()
        for j, c in enumerate(HEAT_CAPACITIES_KJ_PER_K_L)
    }


__all__ = [
    "HEAT_CAPACITIES_KJ_PER_K_L",
    "SHAPES",
    "T_AMBIENT_C",
    "T_WARM_C",
    "engine_temperature_c",
    "warmup_column",
    "warmup_integrals",
]
