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
import tokenize
from functools import lru_cache
from typing import NamedTuple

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


# What pint's unit parser raises for text that is not a unit (found by fuzzing unit-like
# strings): its own errors, the tokenizer's, and plain Python errors from evaluating the
# parsed expression. All of them mean "not a unit".
_NOT_A_UNIT = (ValueError, TypeError, AttributeError, LookupError, ArithmeticError, AssertionError, SyntaxError,
               tokenize.TokenError)


class QuantityError(ValueError):
    """A value could not be read as a quantity of the expected kind."""


@lru_cache(maxsize=1)
def registry():
    """The shared pint unit registry (built on first use; it is slow to build)."""
    import pint

    return pint.UnitRegistry()


class UnitMismatchError(QuantityError):
    """Two units of different physical dimensions (:func:`conversion_factor`).

    Attributes
    ----------
    unit, target : str
        The two unit texts.
    dimension, target_dimension : str
        Their dimensions as pint writes them (``[length] / [mass]``, ``dimensionless``).
    """

    def __init__(self, unit: str, target: str, dimension: str, target_dimension: str):
        self.unit, self.target = unit, target
        self.dimension, self.target_dimension = dimension, target_dimension
        super().__init__(f"unit '{unit}' has dimension {dimension}, expected {target} ({target_dimension})")


@lru_cache(maxsize=512)
def _si(unit: str):
    """(SI factor, pint dimensionality) of a non-empty unit text, after the strict character check."""
    if not _UNIT_CHARS.match(unit) or "**" in unit and re.search(r"\*\*\s*\d{3,}", unit):
        raise QuantityError(f"'{unit}' is not a unit")
    try:
        q = (1.0 * registry().parse_units(unit)).to_base_units()
    except _NOT_A_UNIT as exc:
        raise QuantityError(f"'{unit}' is not a unit ({type(exc).__name__})") from None
    return float(q.magnitude), q.dimensionality


@lru_cache(maxsize=512)
def _unit_factor(unit: str, kind: str | None) -> float:
    """SI factor of ``unit``, checked against the dimension of ``kind`` (any dimension for None)."""
    if not unit:
        return 1.0
    factor, dimensionality = _si(unit)
    if kind is None:
        return factor
    expected = registry().get_dimensionality(DIMENSIONS[kind]) if DIMENSIONS[kind] else {}
    if dict(dimensionality) != dict(expected):
        raise QuantityError(
            f"unit '{unit}' has dimension {dimensionality or 'none'}, "
            f"expected a {kind} ({_EXAMPLE_UNIT[kind]})"
        )
    return factor


def conversion_factor(unit: str, target: str) -> float:
    """The factor converting values in ``unit`` to ``target`` (``"mm/N"`` to ``"m/N"``: 0.001).

    Parameters
    ----------
    unit, target : str
        Unit texts (``"m/s^2/N"``, ``"in/lbf"``), read by the same strict parser as
        :func:`quantity`.

    Returns
    -------
    float

    Raises
    ------
    UnitMismatchError
        If the two have different dimensions.
    QuantityError
        If either is not a unit.
    """
    factor, dimensionality = _si(unit)
    target_factor, target_dimensionality = _si(target)
    if dict(dimensionality) != dict(target_dimensionality):
        raise UnitMismatchError(unit, target, str(dimensionality), str(target_dimensionality))
    return factor / target_factor


def _finite(x: float, text) -> float:
    if not math.isfinite(x):
        raise QuantityError(f"{text!r} is not a finite number")
    return x


def _labelled(where: str, message: str) -> QuantityError:
    return QuantityError(f"{where}: {message}" if where else message)


def quantity(value, kind: str | None, where: str = "", error=None) -> float:
    """Read one quantity of ``kind`` and return it in SI.

    Parameters
    ----------
    value : float, int or str
        A bare number (SI) or a string ``"<number> <unit>"``.
    kind : str or None
        One of :data:`DIMENSIONS`; None takes a unit of any dimension.
    where : str, optional
        What is being read (a key path, a flag), put before the error message.
    error : callable, optional
        ``error(where, message)`` builds the exception raised for a bad value (the
        caller's own error type); the default is a :class:`QuantityError`
        ``"<where>: <message>"``.

    Returns
    -------
    float

    Raises
    ------
    QuantityError
        If the value is not a number with a unit of the right dimension (or what
        ``error`` builds).
    """
    try:
        return _quantity(value, kind)
    except QuantityError as exc:
        raise (error or _labelled)(where, str(exc)) from None


def _quantity(value, kind: str | None) -> float:
    what = kind or "quantity"
    if isinstance(value, bool):
        raise QuantityError(f"expected a {what}, got a boolean")
    if isinstance(value, (int, float)):
        return _finite(float(value), value)
    if not isinstance(value, str):
        raise QuantityError(f"expected a {what} (number or string with unit), got {type(value).__name__}")
    m = _NUMBER.match(value)
    if not m:
        hint = f" ({_EXAMPLE_UNIT[kind]})" if kind else ""
        raise QuantityError(f"'{value}' is not a number followed by a unit{hint}")
    number = _finite(float(m.group(1)), value)
    unit = m.group(2)
    if kind == "angle" and unit in ("deg", "degree", "degrees", "°"):
        return number * math.pi / 180.0
    return number * _unit_factor(unit, kind)


class Reading(NamedTuple):
    """A stack-file value as written: its numbers (not converted), its unit text and
    whether it is a vector."""

    numbers: tuple[float, ...]
    unit: str
    is_vector: bool

    def text(self):
        """The value written back in the same form: a number, a list, ``"1.5 in"`` or
        ``"[1.0, 2.0] in"``."""
        if self.is_vector:
            body = ", ".join(repr(x) for x in self.numbers)
            return f"[{body}] {self.unit}".strip() if self.unit else [float(x) for x in self.numbers]
        return f"{self.numbers[0]!r} {self.unit}".strip() if self.unit else float(self.numbers[0])


def reading(value) -> Reading:
    """Split a number, a list of numbers, ``"<number> <unit>"`` or ``"[a, b, c] <unit>"``
    into its numbers and unit without converting (the unit is checked, of any dimension).

    Raises
    ------
    QuantityError
        If the value is none of these.
    """
    if isinstance(value, bool):
        raise QuantityError("expected a number, got a boolean")
    if isinstance(value, (int, float)):
        return Reading((float(value),), "", False)
    if isinstance(value, list) and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in value):
        return Reading(tuple(float(x) for x in value), "", True)
    if isinstance(value, str):
        m = _VECTOR.match(value)
        if m:
            numbers = _numbers(m.group(1).split(","), value)
            _unit_factor(m.group(2), None)
            return Reading(numbers, m.group(2), True)
        m = _NUMBER.match(value)
        if m:
            _unit_factor(m.group(2), None)
            return Reading((_finite(float(m.group(1)), value),), m.group(2), False)
    raise QuantityError(f"{value!r} is not a number, quantity or vector")


def _numbers(parts, value) -> tuple[float, ...]:
    out = []
    for p in parts:
        try:
            out.append(_finite(float(p), p))
        except ValueError:
            raise QuantityError(f"'{p.strip()}' in '{value}' is not a number") from None
    return tuple(out)


def from_si(value: float, unit: str) -> float:
    """An SI magnitude expressed in ``unit`` (the inverse of :func:`quantity`)."""
    if not unit:
        return value
    ureg = registry()
    _unit_factor(unit, None)
    return float((value * ureg.Quantity(1.0, unit).to_base_units().units).to(unit).magnitude)


def vector(value, kind: str, length: int = 3) -> tuple[float, ...]:
    """Read a vector of ``length`` quantities of ``kind`` in SI.

    Accepts a list of numbers or quantity strings, or one string
    ``"[a, b, c] unit"``.
    """
    if isinstance(value, str):
        m = _VECTOR.match(value)
        if not m:
            raise QuantityError(f"'{value}' is not a vector like '[1, 2, 3] in'")
        factor = _unit_factor(m.group(2), kind)
        out = [x * factor for x in _numbers(m.group(1).split(","), value)]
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
