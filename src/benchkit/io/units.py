"""Unit conversion of rig channels onto the data contract's units (pint, plus a table of rig spellings).

A contract channel's unit is fixed by its name's suffix (``_s`` s, ``_rpm`` r/min, ``_nm`` N·m,
``_c`` °C). A rig channel's unit string (from the file or from ``campaign.json``) is first
looked up in :data:`RIG_SPELLINGS` (spellings common in rig software that pint reads otherwise
or not at all: ``Nm`` is pint's "number-meter", ``U/min`` its "enzyme units per minute") and
then parsed by pint. Every conversion between these units is affine, so it is computed once
as ``contract = scale * value + offset``.

Rotational speed: a unit without an angle (``1/min``, ``1/s``, ``Hz``) counts revolutions, as
rig software means it; a unit with one (``rad/s``, ``deg/s``) is converted as an angular speed.
"""

from __future__ import annotations

from functools import lru_cache

#: contract unit by channel-name suffix (pint spelling)
CONTRACT_UNITS = {"s": "second", "rpm": "revolution / minute", "nm": "newton * meter", "c": "degC"}
#: the contract unit of a suffix, in words for messages
CONTRACT_UNIT_WORDS = {"s": "s", "rpm": "r/min", "nm": "N·m", "c": "°C"}

#: rig spellings -> pint spelling (looked up after stripping spaces at the ends)
RIG_SPELLINGS = {
    "rpm": "revolution / minute",
    "r/min": "revolution / minute",
    "rev/min": "revolution / minute",
    "U/min": "revolution / minute",
    "u/min": "revolution / minute",
    "1/min": "revolution / minute",
    "min^-1": "revolution / minute",
    "min-1": "revolution / minute",
    "1/s": "revolution / second",
    "U/s": "revolution / second",
    "r/s": "revolution / second",
    "rps": "revolution / second",
    "Nm": "newton * meter",
    "N.m": "newton * meter",
    "N·m": "newton * meter",
    "N*m": "newton * meter",
    "N m": "newton * meter",
    "kNm": "kilonewton * meter",
    "lbft": "force_pound * foot",
    "lb-ft": "force_pound * foot",
    "ft-lb": "force_pound * foot",
    "°C": "degC",
    "degC": "degC",
    "deg C": "degC",
    "Cel": "degC",
    "C": "degC",
    "°F": "degF",
    "degF": "degF",
    "K": "kelvin",
}


#: exact conversions of the commonest rig units, so that pint (about 0.3 s to load) is needed only
#: for others: spelling -> (contract suffix, scale, offset); tests check each against pint
EXACT = {
    **{u: ("rpm", 1.0, 0.0) for u in ("rpm", "r/min", "rev/min", "U/min", "u/min", "1/min", "min^-1", "min-1")},
    **{u: ("nm", 1.0, 0.0) for u in ("Nm", "N.m", "N·m", "N*m", "N m", "newton * meter")},
    **{u: ("nm", 1000.0, 0.0) for u in ("kNm", "kN*m", "kN.m", "kN·m", "kN m")},
    **{u: ("c", 1.0, 0.0) for u in ("°C", "degC", "deg C", "Cel", "C")},
    "K": ("c", 1.0, -273.15),
    **{u: ("s", 1.0, 0.0) for u in ("s", "sec", "second")},
    "ms": ("s", 1e-3, 0.0),
}


class UnitProblem(ValueError):
    """A unit string that is unknown or does not fit the contract channel (message in words)."""


@lru_cache(maxsize=1)
def _registry():
    import pint

    return pint.UnitRegistry()


def contract_suffix(contract_channel: str) -> str:
    """The unit suffix of a contract channel name (``input_torque_nm`` -> ``nm``).

    Parameters
    ----------
    contract_channel : str
        A contract channel name, ending in its unit.

    Returns
    -------
    str
        The part after the last ``_``: the unit family the channel is in (``rpm``, ``nm``, ``c``, ``s``).
    """
    return contract_channel.rsplit("_", 1)[1]


@lru_cache(maxsize=256)
def conversion(unit: str, contract_channel: str) -> tuple[float, float]:
    """``(scale, offset)`` with ``contract value = scale * value + offset``.

    Parameters
    ----------
    unit : str
        The rig channel's unit string, e.g. ``kN*m``, ``1/min``, ``°F``
    contract_channel : str
        The contract name it maps to, e.g. ``input_torque_nm``

    Raises
    ------
    UnitProblem
        The unit is unknown to pint and :data:`RIG_SPELLINGS`, or is not a unit of
        the channel's quantity (e.g. ``kg`` for a torque)
    """
    suffix = contract_suffix(contract_channel)
    exact = EXACT.get(unit.strip())
    if exact is not None and exact[0] == suffix:
        return exact[1], exact[2]
    return _pint_conversion(unit, contract_channel)


def _pint_conversion(unit: str, contract_channel: str) -> tuple[float, float]:
    suffix = contract_suffix(contract_channel)
    target = CONTRACT_UNITS[suffix]
    spelled = RIG_SPELLINGS.get(unit.strip(), unit.strip())
    ureg = _registry()
    try:
        q = ureg.Quantity(1.0, spelled)
    except Exception:  # pint raises several types (undefined unit, syntax): all mean "not a unit"
        raise UnitProblem(f"unit '{unit}' is not a known unit") from None
    if suffix == "rpm" and "radian" not in str(q.to_root_units().units):
        # no angle in the unit (1/min, Hz): it counts revolutions
        try:
            spelled = f"revolution * ({spelled})"
            q = ureg.Quantity(1.0, spelled)
        except Exception:  # pragma: no cover - the unit parsed above
            raise UnitProblem(f"unit '{unit}' is not a known unit") from None
    if q.dimensionality != ureg.Quantity(1.0, target).dimensionality:
        raise UnitProblem(
            f"unit '{unit}' is not a unit of {_quantity(suffix)}; "
            f"{contract_channel} is in {CONTRACT_UNIT_WORDS[suffix]}"
        )
    zero = float(ureg.Quantity(0.0, spelled).to(target).magnitude)
    one = float(ureg.Quantity(1.0, spelled).to(target).magnitude)
    scale = one - zero
    # round-off of the factor (e.g. 999.9999999999999 for kN·m) is not a physical difference
    return (_tidy(scale), _tidy(zero))


def same_unit(a: str, b: str, contract_channel: str) -> bool:
    """Whether two unit strings convert to the contract unit identically."""
    return conversion(a, contract_channel) == conversion(b, contract_channel)


def _tidy(x: float) -> float:
    """``x`` snapped to a short decimal within a few ulps of it (999.9999999999999 -> 1000.0)."""
    for digits in range(10):
        r = round(x, digits)
        if abs(r - x) <= 4e-16 * abs(x):
            return r
    return x


def _quantity(suffix: str) -> str:
    return {"s": "time", "rpm": "rotational speed", "nm": "torque", "c": "temperature"}[suffix]
