"""Road load (Eq. 26-30, 47) and vehicle inertia (Eq. 23-24, 31-35)."""

from __future__ import annotations

from dataclasses import dataclass

from benchkit.jit import python
from benchkit.sim import physics
from benchkit.sim.physics import G_MPS2 as G  # gravity [m/s²], as the paper uses


@dataclass(frozen=True)
class RoadLoad:
    """F = f0 + f1 u + f2 u² [N], u in km/h (the chassis-dynamometer / EPA convention, Eq. 47)."""

    f0_n: float
    f1_n_per_kmh: float
    f2_n_per_kmh2: float

    def force(self, speed_mps: float, grade: float = 0.0, mass_kg: float = 0.0) -> float:
        """Road-load force [N] at ``speed_mps``; ``grade`` (rise/run) adds G m i_R (Eq. 30)."""
        return float(
            python(physics.road_force_n)(
                self.f0_n, self.f1_n_per_kmh, self.f2_n_per_kmh2, float(speed_mps), float(grade), float(mass_kg)
            )
        )

    @classmethod
    def from_paper_coefficients(cls, mass_kg: float, cd_a_m2: float) -> "RoadLoad":
        """Eq. 26-28: f in percent (docs/paper-readings.md: W f(0) = 144.2 N), F_w = C_D A u² / 21.15."""
        w = mass_kg * G
        return cls(
            f0_n=w * 0.8753 / 100.0, f1_n_per_kmh=w * 2e-16 / 100.0, f2_n_per_kmh2=w * 4e-5 / 100.0 + cd_a_m2 / 21.15
        )
