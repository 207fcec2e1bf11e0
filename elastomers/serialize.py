"""Stiffness models to and from dictionaries: the one parser of a model description.

A model is written as a dictionary ``{"model": KIND, ...}`` (:meth:`StiffnessModel.to_dict`,
SI numbers) and read back by :func:`model_from_dict`. The kinds are a registry,
:data:`MODEL_KINDS`: each names its keys, the ones it needs, how to read their values and
which class it builds. Stack files (:mod:`ssstack.io.stackfile`) use the same parser with a
:class:`Quantities` of their own, which converts a file's quantities (``"1709.1 lbf/in"``)
to SI and names the file in its errors; :func:`parse_model` names the key path of a bad
value in a :class:`ModelSpecError`.

This module sits above every model module (:mod:`.models`, :mod:`.fractional`,
:mod:`.rational`, :mod:`.viton`), so none of them imports it: no import cycle.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from .fractional import FractionalZener
from .models import Constant, DampingScaled, FourPole, FrequencyTable, StiffnessModel
from .rational import RationalStiffness
from .viton import viton_table


def _at(key: str, sub: str) -> str:
    """The key path ``key.sub`` (``sub`` alone at the top)."""
    return f"{key}.{sub}" if key else sub


class ModelSpecError(ValueError):
    """A model description that cannot be read: ``key`` (a key path) and what was expected.

    Parameters
    ----------
    key : str
        Where the bad value is, e.g. ``"kz.k1"`` (empty for the whole description).
    message : str
        What is wrong and what was expected.
    """

    def __init__(self, key: str, message: str):
        self.key = key
        self.message = message
        super().__init__(f"{key}: {message}" if key else message)


class Quantities(Protocol):
    """How :func:`parse_model` reads values: numbers with units, nested models.

    Each method raises its own error naming ``key`` when the value is not of the kind.
    """

    def scalar(self, value, kind: str, key: str) -> float:
        """One quantity of ``kind`` (``"stiffness"``, ``"damping"``, ``"time"``,
        ``"frequency"``, ``"dimensionless"``) in SI."""

    def vector(self, value, kind: str, key: str, length: int) -> tuple[float, ...]:
        """``length`` quantities of ``kind`` in SI."""

    def model(self, value, key: str) -> StiffnessModel:
        """A nested model (the base of a damping-scaled model)."""


class SI:
    """:class:`Quantities` of plain SI numbers, as :meth:`StiffnessModel.to_dict` writes them."""

    def scalar(self, value, kind: str, key: str) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise ModelSpecError(key, f"expected a number ({kind}, SI), got {value!r}")
        return float(value)

    def vector(self, value, kind: str, key: str, length: int) -> tuple[float, ...]:
        if not isinstance(value, (list, tuple)) or len(value) != length:
            raise ModelSpecError(key, f"expected a list of {length} numbers ({kind}, SI), got {value!r}")
        return tuple(self.scalar(v, kind, f"{key}[{i}]") for i, v in enumerate(value))

    def model(self, value, key: str) -> StiffnessModel:
        if not isinstance(value, dict):
            raise ModelSpecError(key, f"expected a model table, got {type(value).__name__}")
        return parse_model(value, self, key)


@dataclass(frozen=True)
class ModelKind:
    """One kind of model in the registry.

    Attributes
    ----------
    keys : tuple of str
        The keys a description may have (besides ``model``).
    required : tuple of str
        The keys it must have.
    missing : str
        Said when a required key is missing, e.g. ``"four-pole needs k1, k2 and c"``.
    read : callable
        ``read(d, quantities, key) -> tuple``: the constructor's arguments in SI.
    build : callable
        ``build(*args) -> StiffnessModel``; its ``ValueError`` names the whole description.
    """

    keys: tuple[str, ...]
    required: tuple[str, ...]
    missing: str
    read: Callable[[dict, Quantities, str], tuple]
    build: Callable[..., StiffnessModel]


def _read_constant(d, q, key):
    re_ = q.scalar(d["re"], "stiffness", _at(key, "re"))
    return (complex(re_, q.scalar(d.get("im", 0.0), "stiffness", _at(key, "im"))),)


def _read_table(d, q, key):
    f = d["freq_hz"]
    if not isinstance(f, list) or not f:
        raise ModelSpecError(_at(key, "freq_hz"), "expected a non-empty list of frequencies (Hz)")
    n = len(f)
    return (q.vector(f, "frequency", _at(key, "freq_hz"), n), q.vector(d["re"], "stiffness", _at(key, "re"), n),
            q.vector(d["im"], "stiffness", _at(key, "im"), n))


def _read_four_pole(d, q, key):
    return (q.scalar(d["k1"], "stiffness", _at(key, "k1")), q.scalar(d["k2"], "stiffness", _at(key, "k2")),
            q.scalar(d["c"], "damping", _at(key, "c")))


def _read_viton(d, q, key):
    K0 = q.scalar(d["K0"], "stiffness", _at(key, "K0"))
    if not K0 > 0:
        raise ModelSpecError(_at(key, "K0"), f"must be positive, got {K0}")
    return (K0,)


def _read_fractional(d, q, key):
    return (q.scalar(d["k0"], "stiffness", _at(key, "k0")), q.scalar(d["kinf"], "stiffness", _at(key, "kinf")),
            q.scalar(d["tau"], "time", _at(key, "tau")), q.scalar(d["a"], "dimensionless", _at(key, "a")))


def _pairs(value, key) -> tuple[complex, ...]:
    """A list of ``[re, im]`` pairs of plain numbers (rad/s) as complex numbers."""
    if not isinstance(value, list) or not all(
            isinstance(x, list) and len(x) == 2 and
            all(isinstance(c, (int, float)) and not isinstance(c, bool) for c in x) for x in value):
        raise ModelSpecError(key, "expected a list of [re, im] pairs (rad/s)")
    return tuple(complex(a, b) for a, b in value)


def _read_rational(d, q, key):
    poles = _pairs(d.get("poles", []), _at(key, "poles"))
    residues = _pairs(d.get("residues", []), _at(key, "residues"))
    return (q.scalar(d.get("d", 0.0), "stiffness", _at(key, "d")), q.scalar(d.get("e", 0.0), "damping", _at(key, "e")),
            poles, residues)


def _read_damping_scaled(d, q, key):
    base = q.model(d["base"], _at(key, "base"))
    return base, q.scalar(d["factor"], "dimensionless", _at(key, "factor"))


#: The model kinds, by the name under ``model``; in the order error messages list them.
MODEL_KINDS: dict[str, ModelKind] = {
    "constant": ModelKind(("re", "im"), ("re",), "the real part of the stiffness", _read_constant, Constant),
    "table": ModelKind(("freq_hz", "re", "im"), ("freq_hz", "re", "im"), "a table needs freq_hz, re and im",
                       _read_table, FrequencyTable),
    "four-pole": ModelKind(("k1", "k2", "c"), ("k1", "k2", "c"), "four-pole needs k1, k2 and c",
                           _read_four_pole, FourPole),
    "viton-table1": ModelKind(("K0",), ("K0",), "the DC stiffness, e.g. '1709.1 lbf/in'", _read_viton, viton_table),
    "fractional-zener": ModelKind(("k0", "kinf", "tau", "a"), ("k0", "kinf", "tau", "a"),
                                  "fractional Zener needs k0, kinf, tau and a", _read_fractional, FractionalZener),
    "rational": ModelKind(("d", "e", "poles", "residues"), (), "", _read_rational, RationalStiffness),
    "damping-scaled": ModelKind(("factor", "base"), ("factor", "base"), "damping-scaled needs factor and base",
                                _read_damping_scaled, DampingScaled),
}


def check_keys(d: dict, allowed, key: str) -> None:
    """Raise :class:`ModelSpecError` at the first key of ``d`` not in ``allowed``, with the
    closest allowed key as a hint and the allowed keys listed."""
    for k in d:
        if k not in allowed:
            close = difflib.get_close_matches(str(k), sorted(allowed), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            raise ModelSpecError(_at(key, str(k)),
                                 f"unknown key{hint}; expected one of {', '.join(sorted(allowed))}")


def parse_model(d: dict, quantities: Quantities | None = None, key: str = "", *,
                default_kind: str | None = None) -> StiffnessModel:
    """Read one model description: the kind under ``model``, its keys, their values.

    Parameters
    ----------
    d : dict
        ``{"model": KIND, ...}``.
    quantities : Quantities, optional
        How values are read; plain SI numbers (:class:`SI`) if not given.
    key : str
        The key path of ``d``, prefixed to the key named in errors.
    default_kind : str, optional
        The kind when ``d`` has no ``model`` key (stack files: ``"constant"``).

    Raises
    ------
    ModelSpecError
        Naming the key path and what was expected (``quantities`` may raise its own errors).
    """
    q = SI() if quantities is None else quantities
    name = d.get("model", default_kind)
    kind = MODEL_KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        names = list(MODEL_KINDS)
        raise ModelSpecError(_at(key, "model"), f"unknown model {name!r}; expected "
                             f"{', '.join(names[:-1])} or {names[-1]}")
    check_keys(d, {"model", *kind.keys}, key)
    for k in kind.required:
        if k not in d:
            raise ModelSpecError(_at(key, k), f"missing ({kind.missing})")
    args = kind.read(d, q, key)
    try:
        return kind.build(*args)
    except (ValueError, TypeError) as exc:
        raise ModelSpecError(key, str(exc)) from None


def model_from_dict(d: dict) -> StiffnessModel:
    """Rebuild a model from :meth:`StiffnessModel.to_dict` output (SI numbers).

    Raises
    ------
    ModelSpecError
        A ``ValueError`` naming the key and what was expected.
    """
    return parse_model(d)


def model_to_dict(model: StiffnessModel, *, bare_constants: bool = False):
    """The description :func:`model_from_dict` reads back exactly (SI numbers).

    Parameters
    ----------
    model : StiffnessModel
    bare_constants : bool
        Write a real constant as its bare number (as stack files do: ``kz = 1.5e5``).
    """
    if bare_constants and isinstance(model, Constant) and model.value.imag == 0.0:
        return model.value.real
    return model.to_dict()
