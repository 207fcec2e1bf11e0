"""The reader's context: which file, the key paths in errors, the allowed keys, quantities.

A :class:`FileReader` is immutable: it knows the file (for error messages) and the named
stiffness models (``[stiffness]``) and spring types (``[spring_type]``) read so far; reading
one more gives a new reader (:meth:`FileReader.with_model`). The section readers
(:mod:`.bodies`, :mod:`.springs`, :mod:`.signals`, :mod:`.extensions`) are functions of a
reader, a table and its key path. Quantities are read by the one parser,
:func:`ssstack.model.units.quantity`; unknown keys are reported with the closest allowed one
(:func:`elastomers.serialize.check_keys`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from types import MappingProxyType

from elastomers.models import StiffnessModel
from elastomers.serialize import ModelSpecError, check_keys

from ...model import units
from ...model.errors import StackError, StackFileError
from ...model.geometry import AXIS_VECTORS
from ...model.stack import GROUND


def _empty() -> Mapping:
    return MappingProxyType({})


@dataclass(frozen=True)
class FileReader:
    """Reads one stack file's data, keeping the file name for error messages.

    Attributes
    ----------
    source : str
        The file (or ``"<dict>"``), named in every error.
    models : Mapping[str, StiffnessModel]
        The ``[stiffness]`` models read so far, by name (``{ref = NAME}``).
    templates : Mapping[str, dict]
        The ``[spring_type]`` tables, by name (``type = NAME``).
    """

    source: str
    models: Mapping[str, StiffnessModel] = field(default_factory=_empty)
    templates: Mapping[str, dict] = field(default_factory=_empty)

    def with_model(self, name: str, model: StiffnessModel) -> FileReader:
        """This reader with one more named stiffness model."""
        return replace(self, models=MappingProxyType({**self.models, name: model}))

    def with_templates(self, templates: Mapping[str, dict]) -> FileReader:
        """This reader with the file's spring types."""
        return replace(self, templates=MappingProxyType(dict(templates)))

    def error(self, key: str, message: str) -> StackFileError:
        """The error naming this file, ``key`` and ``message``."""
        return StackFileError(self.source, key, message)

    def table(self, value, key: str) -> dict:
        """``value`` if it is a table, else an error."""
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {type(value).__name__}")
        return value

    def array(self, data: dict, key: str) -> list:
        """The array of tables ``data[key]`` (empty if not given)."""
        v = data.get(key, [])
        if not isinstance(v, list):
            raise self.error(key, f"expected an array of tables ([[{key}]])")
        return v

    def keys(self, d: dict, allowed: set, key: str) -> None:
        """An error at the first key of ``d`` not in ``allowed`` (with a did-you-mean)."""
        try:
            check_keys(d, allowed, key)
        except ModelSpecError as exc:
            raise self.error(exc.key, exc.message) from None

    def string(self, d: dict, k: str, key: str, default=None) -> str:
        """The string ``d[k]``: required and non-empty without a ``default``."""
        if k not in d:
            if default is None:
                raise self.error(f"{key}.{k}", "missing (expected a string)")
            return default
        v = d[k]
        if not isinstance(v, str) or (default is None and not v.strip()):
            raise self.error(f"{key}.{k}", f"expected a non-empty string, got {v!r}")
        return v

    def q(self, value, kind: str, key: str) -> float:
        """One quantity of ``kind`` in SI (:func:`ssstack.model.units.quantity`)."""
        return units.quantity(value, kind, key, self.error)

    def vec(self, value, kind: str, key: str, length: int = 3) -> tuple[float, ...]:
        """A vector of ``length`` quantities of ``kind`` in SI."""
        try:
            return units.vector(value, kind, length)
        except units.QuantityError as exc:
            raise self.error(key, str(exc)) from None

    def matrix(self, value, kind: str, key: str) -> tuple[tuple[float, ...], ...]:
        """A 3x3 matrix of quantities of ``kind`` in SI."""
        try:
            return units.matrix(value, kind)
        except units.QuantityError as exc:
            raise self.error(key, str(exc)) from None

    def direction(self, value, key: str) -> tuple[float, ...]:
        """A non-zero direction vector, or an axis name (``'x'``, ``'-y'``, ...)."""
        if isinstance(value, str) and value in AXIS_VECTORS:
            return AXIS_VECTORS[value]
        v = self.vec(value, "dimensionless", key)
        if not any(v):
            raise self.error(key, "a direction must be a non-zero vector (or 'x', '-y', ...)")
        return v

    def positive(self, value: float, key: str) -> float:
        """``value`` if it is > 0, else an error at ``key``."""
        if not value > 0:
            raise self.error(key, f"must be positive, got {value}")
        return value

    def build(self, key: str, fn, *args, **kwargs):
        """``fn(*args, **kwargs)``, its model errors reported at ``key``."""
        try:
            return fn(*args, **kwargs)
        except StackFileError:
            raise
        except (StackError, ValueError, TypeError) as exc:
            raise self.error(key, str(exc)) from None

    def ends(self, d: dict, key: str, known, hint: str, listed: str) -> tuple[str, str]:
        """The two names of ``d['between']``, each ``'ground'`` or one of ``known``."""
        between = d.get("between")
        if not (isinstance(between, list) and len(between) == 2 and all(isinstance(b, str) for b in between)):
            raise self.error(f"{key}.between", hint)
        for b in between:
            if b != GROUND and b not in known:
                raise self.error(f"{key}.between", f"body '{b}' is not defined ({listed})")
        return between[0], between[1]
