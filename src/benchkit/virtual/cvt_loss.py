"""The drum car's CVT loss: the virtual rig's physical unit (``PaperLikeTruth``), tabulated for speed.

The truth's input-referred torque loss L = a (1 - eta(i, n, a, theta)), a = max(|T_in|, 0.5 N·m),
is a quadratic in a at fixed ratio, speed and oil temperature (its drag and pump terms are
constant or linear in a, the belt and gear terms proportional to a, and the slip factor linear
in a). So it is tabulated exactly in torque: on a grid of ratio x input speed x oil temperature
the three coefficients q0 + q1 a + q2 a² come from the truth at a = 50, 100 and 150 N·m, and
the loop interpolates them trilinearly (``tests/virtual`` checks the table against the truth).

Hidden effects on the loss (sizes from ``DrumEffects``; both off: the unit as the bench
measured it, at the bench's 80 °C):

``oil_temperature`` s
    L(80 °C) + s (L(theta) - L(80 °C)), theta the car's oil temperature: the truth's viscosity
    law (drag ~ sqrt(nu), pump ~ nu^0.2), not a linear factor in theta.
``speed_interpolation`` k
    L(n) + k (L(n) - L(n_band)), n_band the bench speed of the paper's Eq. 45 band of n: the
    continuous speed law of the truth amplified between the bench speeds, zero at them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from benchkit.virtual.lookup import cell
from benchkit.virtual.truth import get_truth

BENCH_OIL_C = 80.0
BENCH_SPEEDS_RPM = (1000.0, 1500.0, 2000.0, 2500.0, 3000.0)
_RATIOS = tuple(float(x) for x in np.linspace(0.378, 2.631, 91))
_SPEEDS = tuple(float(x) for x in [0, 50, 100, 200, 300, 400, 500, *range(600, 7001, 100)])
_OILS = tuple(float(x) for x in np.arange(20.0, 140.1, 5.0))
_FIT_TORQUES = (50.0, 100.0, 150.0)


def truth_loss_nm(ratio, speed_rpm, torque_nm, oil_c, truth_name: str = "paper"):
    """The truth's loss [N·m] evaluated directly (arrays broadcast), for the table and its test;
    ``truth_name``: the virtual rig's unit (``benchkit.virtual.truth.TRUTHS``, a paper-like one)."""
    truth = get_truth(truth_name)
    a = np.maximum(np.abs(np.asarray(torque_nm, dtype=float)), 0.5)
    n = np.maximum(np.asarray(speed_rpm, dtype=float), 1.0)
    return a * (1.0 - truth.efficiency(ratio, n, a, oil_c))


@lru_cache(maxsize=4)
def _coefficients(truth_name: str = "paper") -> list[float]:
    """Flat list of (q0, q1, q2) per (ratio, speed, oil) grid node, ratio slowest."""
    i, n, th = np.meshgrid(_RATIOS, _SPEEDS, _OILS, indexing="ij")
    loss = np.array([truth_loss_nm(i, n, a, th, truth_name) for a in _FIT_TORQUES])
    vandermonde = np.array([[1.0, a, a * a] for a in _FIT_TORQUES])
    q = np.einsum("kj,j...->...k", np.linalg.inv(vandermonde), loss)
    return q.ravel().tolist()


def band_speed_rpm(n: float) -> float:
    """The bench speed of n's band (Eq. 45): 1000 up to 1250, 1500 up to 1750, ..., 3000 above 2750."""
    for edge, speed in zip((1250.0, 1750.0, 2250.0, 2750.0), BENCH_SPEEDS_RPM):
        if n <= edge:
            return speed
    return BENCH_SPEEDS_RPM[-1]


class CvtLoss:
    """Loss [N·m] at (ratio, input speed [r/min], input torque [N·m], oil [°C]) with the hidden effects."""

    def __init__(self, oil_temperature: float = 0.0, speed_interpolation: float = 0.0, truth: str = "paper"):
        self.q = _coefficients(truth)
        self.s_oil = float(oil_temperature)
        self.k_speed = float(speed_interpolation)
        self._n_s, self._n_o = len(_SPEEDS), len(_OILS)

    def base(self, ratio: float, n: float, torque: float, oil_c: float) -> float:
        """The tabulated truth L(i, n, T, theta) [N·m]."""
        a = max(abs(torque), 0.5)
        ki, wi = cell(_RATIOS, ratio)
        kn, wn = cell(_SPEEDS, n)
        ko, wo = cell(_OILS, oil_c)
        q, ns, no = self.q, self._n_s, self._n_o
        out = 0.0
        for di, fi in ((0, 1.0 - wi), (1, wi)):
            if fi == 0.0:
                continue
            for dn, fn in ((0, 1.0 - wn), (1, wn)):
                if fn == 0.0:
                    continue
                for do, fo in ((0, 1.0 - wo), (1, wo)):
                    if fo == 0.0:
                        continue
                    j = 3 * (((ki + di) * ns + kn + dn) * no + ko + do)
                    out += fi * fn * fo * (q[j] + a * (q[j + 1] + a * q[j + 2]))
        return out

    def __call__(self, ratio: float, n: float, torque: float, oil_c: float) -> float:
        loss = self.base(ratio, n, torque, BENCH_OIL_C)
        if self.s_oil:
            loss += self.s_oil * (self.base(ratio, n, torque, oil_c) - loss)
        if self.k_speed:
            loss += self.k_speed * (loss - self.base(ratio, band_speed_rpm(n), torque, BENCH_OIL_C))
        return max(loss, 0.0)
