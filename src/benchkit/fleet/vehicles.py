"""A generic CVT car from one row of the fleet table (no per-car tuning).

Per row: test mass = EPA equivalent test weight; road load = the EPA target coefficients
(coast-down, vehicle in neutral: tyres, aero, wheel bearings; the CVT's own loss comes from the
map); engine = the bundled Saturn 1.9 L map scaled in torque to the rated power (BSFC kept at the
same relative load), friction from the car's displacement; CVT = the bench map artefact scaled
to the engine's torque, T_loss'(i, n, T) = k T_loss(i, n, T / k) with k = peak engine torque /
the map's highest grid torque; overdrive ratio from the N/V ratio with a generic wheel radius,
ratio spread 7 (typical of belt CVTs); benchkit's default torque converter and driver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from benchkit.sim.model import CvtLoss, Driveline
from benchkit.sim.presets import (
    SOURCE_DISPLACEMENT_L,
    SOURCE_POWER_KW,
    default_torque_converter,
    scaled_engine,
    variogram_for,
)
from benchkit.sim.road import RoadLoad

LBF_N = 4.4482216152605
MPH_KMH = 1.609344
LB_KG = 0.45359237
KW_PER_HP = 0.745699872


@dataclass(frozen=True)
class GenericDefaults:
    """The fleet's generic assumptions (chosen once for all cars, never per car)."""

    wheel_radius_m: float = 0.32
    ratio_spread: float = 7.0
    idle_speed_rpm: float = 700.0
    fuel_cutoff_rpm: float = 1100.0
    fuel_scale: float = 1.0  # a fleet-wide fuel-map factor (modern engine vs the 1991 source map)
    part_load_by_displacement: bool = True  # part-load fuel like the displacement, full load like the power
    j_engine_per_l_kgm2: float = 0.08
    j_cvt_input_kgm2: float = 0.05
    j_cvt_output_kgm2: float = 0.08
    j_wheel_kgm2: float = 0.9


def road_load_si(a_lbf: float, b_lbf_per_mph: float, c_lbf_per_mph2: float) -> RoadLoad:
    """EPA target coefficients (lbf, lbf/mph, lbf/mph²) -> F = f0 + f1 u + f2 u² [N], u in km/h."""
    return RoadLoad(f0_n=a_lbf * LBF_N, f1_n_per_kmh=b_lbf_per_mph * LBF_N / MPH_KMH,
                    f2_n_per_kmh2=c_lbf_per_mph2 * LBF_N / MPH_KMH**2)


def overdrive_ratio(n_v_rpm_per_mph: float, axle_ratio: float, wheel_radius_m: float) -> float:
    """CVT ratio at the N/V ratio: N/V = 60 * 0.44704 / (2 pi r) * axle * i."""
    return n_v_rpm_per_mph * 2.0 * math.pi * wheel_radius_m / (60.0 * 0.44704 * axle_ratio)


def scaled_cvt_loss(loss: CvtLoss, k: float) -> CvtLoss:
    """T_loss'(i, n, T) = k T_loss(i, n, T / k): the map of a CVT k times as strong.

    A map lookup is scaled as a map (``MapSet.scaled_in_torque``), so that the simulator's
    compiled loop can run it; any other loss function is wrapped.
    """
    owner = getattr(loss, "__self__", None)
    if getattr(loss, "__name__", "") == "torque_loss_nm" and hasattr(owner, "maps") and hasattr(owner, "bound"):
        from benchkit.maps.lookup import MapLookup

        return MapLookup(owner.maps.scaled_in_torque(k), owner.method, bound=owner.bound).torque_loss_nm

    def scaled(ratio, n, t):
        return k * loss(ratio, n, t / k)

    return scaled


def car_driveline(row: dict, cvt_loss: CvtLoss, map_max_torque_nm: float,
                  defaults: GenericDefaults = GenericDefaults()) -> Driveline:
    """The generic driveline of one fleet row (see module docstring)."""
    d = defaults
    power_kw = float(row["rated_hp"]) * KW_PER_HP
    disp = float(row["displacement_l"])
    engine = scaled_engine(power_kw / SOURCE_POWER_KW, fuel_cutoff_rpm=d.fuel_cutoff_rpm,
                           idle_speed_rpm=d.idle_speed_rpm, displacement_l=disp,
                           part_load_scale=disp / SOURCE_DISPLACEMENT_L if d.part_load_by_displacement else None)
    if d.fuel_scale != 1.0:
        from dataclasses import replace

        engine = replace(engine, fuel_g_per_s=[[z * d.fuel_scale for z in r] for r in engine.fuel_g_per_s])
    i_min = overdrive_ratio(float(row["n_v_ratio"]), float(row["axle_ratio"]), d.wheel_radius_m)
    k = max(engine.max_torque_nm) / map_max_torque_nm
    dl = Driveline(name=f"{row['make']} {row['model']} ({row['test_vehicle_id']})", engine=engine,
                   torque_converter=default_torque_converter(),
                   road=road_load_si(row["target_a_lbf"], row["target_b_lbf_per_mph"], row["target_c_lbf_per_mph2"]),
                   cvt_loss=scaled_cvt_loss(cvt_loss, k), schedule=None,
                   mass_kg=float(row["etw_lb"]) * LB_KG, wheel_radius_m=d.wheel_radius_m,
                   final_drive_ratio=float(row["axle_ratio"]), ratio_min=i_min, ratio_max=i_min * d.ratio_spread,
                   j_engine_kgm2=d.j_engine_per_l_kgm2 * disp, j_cvt_input_kgm2=d.j_cvt_input_kgm2,
                   j_cvt_output_kgm2=d.j_cvt_output_kgm2, j_wheel_kgm2=d.j_wheel_kgm2,
                   notes={"fleet_row": int(row.get("row", 0)), "cvt_torque_scale": k})
    dl.schedule = variogram_for(dl)
    return dl
