"""Forward driveline simulation (Eq. 1-36, 46): driving cycles, the car's components, one time loop.

The public API::

    from benchkit.sim import simulate, simulate_batch, get_cycle, paper_car, build_driveline

``simulate(driveline, cycle, mode)`` runs one forecast (``SimResult``); ``simulate_batch`` runs
many variants of one driveline; ``forecast`` adds the map's bound range. Components: ``Engine``,
``TorqueConverter``, ``RoadLoad``, ``SpeedSchedule``, ``Standstill``, ``ThermalOil``, wired in a
``Driveline``. The physics is one numba source (``benchkit.sim.physics``, ``benchkit.sim.kernel``),
run compiled or as plain Python (``implementation="python"``).
"""

from __future__ import annotations

#: public name -> the module that defines it (imported on first use: ``import benchkit.sim.physics``
#: stays light for the worker processes and the command line)
_API = {
    "BATCH_COLUMNS": "batch",
    "BATCH_PARAMETERS": "batch",
    "simulate_batch": "batch",
    "PRESETS": "build",
    "build_driveline": "build",
    "driveline_from_vehicle": "build",
    "tabulate_loss": "compiled",
    "Cycle": "cycles",
    "get_cycle": "cycles",
    "list_cycles": "cycles",
    "read_cycle_csv": "cycles",
    "Engine": "engine",
    "engine_from_files": "engine",
    "PAPER_TABLE": "forecast",
    "Forecast": "forecast",
    "forecast": "forecast",
    "IMPLEMENTATIONS": "loop",
    "SimResult": "loop",
    "simulate": "loop",
    "Driveline": "model",
    "Standstill": "model",
    "ThermalOil": "oil",
    "paper_car": "presets",
    "RoadLoad": "road",
    "SpeedSchedule": "schedule",
    "read_schedule_csv": "schedule",
    "TorqueConverter": "torque_converter",
}


def __getattr__(name: str):
    if name in _API:
        from importlib import import_module

        value = getattr(import_module(f"benchkit.sim.{_API[name]}"), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'benchkit.sim' has no attribute {name!r}")


def __dir__():
    return sorted([*globals(), *_API])


__all__ = [  # noqa: F822 - defined lazily by __getattr__
    "BATCH_COLUMNS",
    "BATCH_PARAMETERS",
    "IMPLEMENTATIONS",
    "PAPER_TABLE",
    "PRESETS",
    "Cycle",
    "Driveline",
    "Engine",
    "Forecast",
    "RoadLoad",
    "SimResult",
    "SpeedSchedule",
    "Standstill",
    "ThermalOil",
    "TorqueConverter",
    "build_driveline",
    "driveline_from_vehicle",
    "engine_from_files",
    "forecast",
    "get_cycle",
    "list_cycles",
    "paper_car",
    "read_cycle_csv",
    "read_schedule_csv",
    "simulate",
    "simulate_batch",
    "tabulate_loss",
]
