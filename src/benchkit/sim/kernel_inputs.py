"""The records the time loop (``benchkit.sim.kernel``) takes and the columns it writes.

Named tuples, so that the loop reads ``eng.max_torque_nm`` instead of ``eng[1]``; numba compiles
them as typed records. ``benchkit.sim.compiled`` fills them from a :class:`Driveline`.
"""

from __future__ import annotations

from collections import namedtuple

#: per-variant parameter matrix, one row per variant, these columns
PAR = (
    "mass_kg",
    "final_drive_ratio",
    "ratio_min",
    "ratio_max",
    "loss_blend",
    "schedule_speed_scale",
    "f0_n",
    "f1_n_per_kmh",
    "f2_n_per_kmh2",
)
P_MASS, P_FINAL_DRIVE, P_RATIO_MIN, P_RATIO_MAX, P_BLEND, P_SCHEDULE_SCALE, P_F0, P_F1, P_F2 = range(len(PAR))

#: the vehicle's fixed numbers
VehicleIn = namedtuple(
    "VehicleIn",
    (
        "wheel_radius_m",
        "j_cvt_output_kgm2",
        "n_wheels",
        "j_wheel_kgm2",
        "j_engine_kgm2",
        "j_cvt_input_kgm2",
        "tcc_lock_kmh",
        "tcc_unlock_kmh",
        "ratio_rate_per_s",
        "ratio_time_constant_s",
        "throttle_filter_s",
        "peak_power_w",
        "peak_torque_nm",
        "fuel_density_kg_per_l",
        "standstill_neutral",
        "standstill_drag_nm",
    ),
)
#: the driver's gains (``benchkit.sim.driver.DriverParams``)
DriverIn = namedtuple("DriverIn", ("kp_per_s", "ki_per_s2", "integral_limit_mps_s", "force_rate_n_per_s"))
#: the cycle on the time grid
CycleIn = namedtuple(
    "CycleIn", ("dt_s", "v_ref_mps", "v_ahead_mps", "a_ref_mps2", "grade", "band_lo_kmh", "band_hi_kmh")
)
#: engine tables (``benchkit.sim.engine.Engine``)
EngineIn = namedtuple(
    "EngineIn",
    (
        "throttle_speeds_rpm",
        "throttle_axis_pct",
        "throttle_torque_nm",
        "accessory_speeds_rpm",
        "accessory_torque_nm",
        "fuel_speeds_rpm",
        "fuel_torques_nm",
        "fuel_g_per_s",
        "fuel_cutoff_rpm",
        "idle_speed_rpm",
        "max_speed_rpm",
    ),
)
#: torque converter (``benchkit.sim.torque_converter.TorqueConverter``)
ConverterIn = namedtuple("ConverterIn", ("speed_ratio", "pump_coeff", "torque_ratio"))
#: ratio schedule: target CVT input speed over vehicle speed x throttle (or pedal) [%]
ScheduleIn = namedtuple("ScheduleIn", ("vehicle_speeds_kmh", "axis_pct", "input_speed_rpm", "by_pedal"))
#: CVT loss map tables (mean, lower, upper stacked) and the driveline's loss law
MapIn = namedtuple(
    "MapIn", ("rule", "speeds_rpm", "edges_rpm", "ratios", "torques_nm", "loss_nm", "slope_hi", "k_lo", "interp_weight")
)
#: oil-temperature model (``benchkit.sim.oil.ThermalOil``) and the loss's oil law
OilIn = namedtuple(
    "OilIn",
    (
        "enabled",
        "initial_c",
        "heat_capacity_j_per_k",
        "warmer_w_per_k",
        "coolant_c",
        "cooler_w_per_k",
        "cooler_open_w_per_k",
        "thermostat_c",
        "ambient_c",
        "loss_per_k",
        "ref_c",
        "law",
        "cooler_w_per_k_per_kmh",
    ),
)

#: where the engine's work goes (the energy audit's sinks, ``benchkit.sim.loop.AUDIT``) [J]
ENERGY_SINKS = (
    "accessory_loss_j",
    "tc_loss_j",
    "cvt_loss_j",
    "brake_energy_j",
    "road_load_work_j",
    "kinetic_energy_change_j",
)
#: per-variant outputs, in column order
OUT = (
    "fuel_g",
    "distance_km",
    "engine_work_j",
    "engine_work_positive_j",
    *ENERGY_SINKS,
    "max_abs_deviation_kmh",
    "sum_sq_deviation_kmh2",
    "steps_outside_tolerance",
)
(
    O_FUEL_G,
    O_DISTANCE_KM,
    O_ENGINE_WORK_J,
    O_ENGINE_WORK_POSITIVE_J,
    O_ACCESSORY_J,
    O_TC_LOSS_J,
    O_CVT_LOSS_J,
    O_BRAKE_J,
    O_ROAD_J,
    O_KINETIC_J,
    O_MAX_DEV_KMH,
    O_SUM_SQ_DEV,
    O_STEPS_OUTSIDE,
) = range(len(OUT))

#: recorded series of variant 0, in column order
SERIES = (
    "time_s",
    "target_speed_kmh",
    "vehicle_speed_kmh",
    "pedal_pct",
    "throttle_pct",
    "ratio",
    "tcc_locked",
    "engine_speed_rpm",
    "engine_torque_nm",
    "cvt_input_speed_rpm",
    "cvt_input_torque_nm",
    "cvt_loss_nm",
    "cvt_efficiency",
    "brake_force_n",
    "fuel_rate_lph",
    "fuel_cumulative_l",
    "oil_temp_c",
)
(
    S_TIME,
    S_TARGET_KMH,
    S_SPEED_KMH,
    S_PEDAL,
    S_THROTTLE,
    S_RATIO,
    S_TCC,
    S_ENGINE_RPM,
    S_ENGINE_NM,
    S_CVT_IN_RPM,
    S_CVT_IN_NM,
    S_CVT_LOSS_NM,
    S_CVT_EFF,
    S_BRAKE_N,
    S_FUEL_LPH,
    S_FUEL_CUM_L,
    S_OIL_C,
) = range(len(SERIES))
N_SERIES = len(SERIES)
