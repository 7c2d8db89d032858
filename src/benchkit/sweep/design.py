"""From a spec's parameters to the list of variants: the cross product, or a Latin hypercube."""

from __future__ import annotations

import itertools

import numpy as np

from benchkit.sweep.spec import Range, SweepSpec, Values


def _grid_values(vals: Values) -> list[float | str]:
    if isinstance(vals, Range):
        if vals.num is None:  # refused by the spec's validation; stated for the type
            raise ValueError("a range in a grid design needs num")
        return [float(x) for x in np.linspace(vals.min, vals.max, vals.num)]
    return [float(v) if not isinstance(v, str) else v for v in vals]


def design_variants(spec: SweepSpec) -> list[dict[str, float | str]]:
    """Every variant of ``spec``, as ``{parameter: value}`` in a fixed order.

    ``grid``: the cross product of the value lists, first parameter slowest. ``lhs``: ``samples``
    points of a scrambled Latin hypercube (``scipy.stats.qmc``, seeded by ``design.seed``); a range
    is sampled over [min, max], a list by picking the value whose equal share of [0, 1) holds
    the sample.
    """
    names = list(spec.parameters)
    if spec.design.kind == "grid":
        axes = [_grid_values(spec.parameters[n]) for n in names]
        return [dict(zip(names, combo)) for combo in itertools.product(*axes)]
    from scipy.stats import qmc

    u = qmc.LatinHypercube(d=len(names), seed=spec.design.seed).random(spec.design.samples)
    out = []
    for row in u:
        v: dict[str, float | str] = {}
        for n, x in zip(names, row):
            vals = spec.parameters[n]
            if isinstance(vals, Range):
                v[n] = float(vals.min + x * (vals.max - vals.min))
            else:
                pick = vals[min(int(x * len(vals)), len(vals) - 1)]
                v[n] = float(pick) if not isinstance(pick, str) else pick
        out.append(v)
    return out
