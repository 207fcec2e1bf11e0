"""Quantities with units, parsed with pint into SI floats.

Bare numbers are SI. Strings carry a number and a unit (``"815 lb"``,
``"1709.1 lbf/in"``, ``"2.17e8 dyn/cm"``); vectors may carry one unit for all
components (``"[47.5, 36, 8.5] in"``) or be lists of quantities.
Nothing is evaluated: the number is read by :func:`float` and the unit by pint's
unit parser after a strict character check.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache

#: Physical dimensions of the quantities a stack file may hold, as pint
#: dimensionality strings.
DIMENSIONS = {
    "mass": "[mass]",
    "length": "[length]",
    "stiffness": "[mass] / [time] ** 2",
    "damping": "[mass] / [time]",
    "inertia": "[mass] * [length] ** 2",
    "density": "[mass] / [length] ** 3",
    "pressure": "[mass] / [length] / [time] ** 2",
    "frequency": "1 / [time]",
    "time": "[time]",
    "angle": "",
    "dimensionless": "",
    "force": "[mass] * [length] / [time] ** 2",
    "velocity": "[length] / [time]",
    "acceleration": "[length] / [time] ** 2",
    "angular velocity": "1 / [time]",
    "angular acceleration": "1 / [time] ** 2",
}

_EXAMPLE_UNIT = {
    "mass": "kg, lb",
    "length": "m, in",
    "stiffness": "N/m, lbf/in, dyn/cm",
    "damping": "N s/m, dyn s/cm",
    "inertia": "kg m^2, lb in^2",
    "density": "kg/m^3, g/cm^3",
    "pressure": "Pa, MPa, psi",
    "frequency": "Hz",
    "time": "s, ms",
    "angle": "rad, deg",
    "dimensionless": "no unit",
    "force": "N, lbf",
    "velocity": "m/s",
    "acceleration": "m/s^2",
    "angular velocity": "rad/s",
    "angular acceleration": "rad/s^2",
}

_NUMBER = re.compile(r"^\s*([+-]?(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)\s*(.*?)\s*$")
_VECTOR = re.compile(r"^\s*\[([^\[\]]*)\]\s*(.*?)\s*$")
_MATRIX = re.compile(r"^\s*\[\s*(\[.*\])\s*\]\s*([^\]]*?)\s*$")
_UNIT_CHARS = re.compile(r"^[A-Za-z_ ./*^()\-0-9µ°]{0,64}$")


class QuantityError(ValueError):
    """A value could not be read as a quantity of the expected kind."""


@lru_cache(maxsize=1)
def registry():
    """The shared pint unit registry (built on first use; it is slow to build)."""
    import pint

    return pint.UnitRegistry()


@lru_cache(maxsize=512)
def _unit_factor(unit: str, kind: str) -> float:
    """SI factor of ``unit``, checked against the dimension of ``kind``."""
    if not unit:
        return 1.0
    if not _UNIT_CHARS.match(unit) or "**" in unit and re.search(r"\*\*\s*\d{3,}", unit):
        raise QuantityError(f"'{unit}' is not a unit")
    ureg = registry()
    try:
        parsed = ureg.parse_units(unit)
        q = (1.0 * parsed).to_base_units()
    except Exception as exc:  # pint raises many types; all mean "not a unit"
        raise QuantityError(f"'{unit}' is not a unit ({type(exc).__name__})") from None
    expected = ureg.get_dimensionality(DIMENSIONS[kind]) if DIMENSIONS[kind] else {}
    if dict(q.dimensionality) != dict(expected):
        raise QuantityError(
            f"unit '{unit}' has dimension {q.dimensionality or 'none'}, "
            f"expected a {kind} ({_EXAMPLE_UNIT[kind]})"
        )
    return float(q.magnitude)


def _finite(x: float, text) -> float:
    if not math.isfinite(x):
        raise QuantityError(f"{text!r} is not a finite number")
    return x


def quantity(value, kind: str) -> float:
    """Read one quantity of ``kind`` and return it in SI.

    Parameters
    ----------
    value : float, int or str
        A bare number (SI) or a string ``"<number> <unit>"``.
    kind : str
        One of :data:`DIMENSIONS`.

    Returns
    -------
    float

    Raises
    ------
    QuantityError
        If the value is not a number with a unit of the right dimension.
    """
    if isinstance(value, bool):
        raise QuantityError(f"expected a {kind}, got a boolean")
    if isinstance(value, (int, float)):
        return _finite(float(value), value)
    if not isinstance(value, str):
        raise QuantityError(f"expected a {kind} (number or string with unit), got {type(value).__name__}")
    m = _NUMBER.match(value)
    if not m:
        raise QuantityError(f"'{value}' is not a number followed by a unit ({_EXAMPLE_UNIT[kind]})")
    number = _finite(float(m.group(1)), value)
    unit = m.group(2)
    if kind == "angle" and unit in ("deg", "degree", "degrees", "°"):
        return number * math.pi / 180.0
    return number * _unit_factor(unit, kind)


def vector(value, kind: str, length: int = 3) -> tuple[float, ...]:
    """Read a vector of ``length`` quantities of ``kind`` in SI.

    Accepts a list of numbers or quantity strings, or one string
    ``"[a, b, c] unit"``.
    """
    if isinstance(value, str):
        m = _VECTOR.match(value)
        if not m:
            raise QuantityError(f"'{value}' is not a vector like '[1, 2, 3] in'")
        parts = [p for p in m.group(1).split(",")]
        factor = _unit_factor(m.group(2), kind)
        out = []
        for p in parts:
            try:
                out.append(_finite(float(p), p) * factor)
            except ValueError:
                raise QuantityError(f"'{p.strip()}' in '{value}' is not a number") from None
    elif isinstance(value, (list, tuple)):
        out = [quantity(v, kind) for v in value]
    else:
        raise QuantityError(f"expected a vector of {length} {kind} values, got {type(value).__name__}")
    if len(out) != length:
        raise QuantityError(f"expected {length} components, got {len(out)}")
    return tuple(out)


def matrix(value, kind: str, shape=(3, 3)) -> tuple[tuple[float, ...], ...]:
    """Read a matrix as a list of rows, or one string ``"[[..], [..], [..]] unit"``."""
    if isinstance(value, str):
        m = _MATRIX.match(value)
        if not m:
            raise QuantityError(f"'{value}' is not a matrix like '[[1, 0, 0], [0, 1, 0], [0, 0, 1]] kg m^2'")
        unit = m.group(2)
        rows = re.findall(r"\[([^\[\]]*)\]", m.group(1))
        value = [f"[{r}] {unit}" for r in rows]
    if not isinstance(value, (list, tuple)):
        raise QuantityError(f"expected a {shape[0]}x{shape[1]} matrix (list of rows), got {type(value).__name__}")
    if len(value) != shape[0]:
        raise QuantityError(f"expected {shape[0]} rows, got {len(value)}")
    return tuple(vector(row, kind, shape[1]) for row in value)


def format_value(v, digits: int = 5) -> str:
    """A parameter value for people: floats to ``digits`` significant digits, lists element-wise."""
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(format_value(x, digits) for x in v) + "]"
    return str(v)
