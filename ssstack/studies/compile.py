"""Compilation of a sweep's parameters into updates of the assembled matrices.

Each parameter's key paths are read once: a spring axis's stiffness (``spring[pad11].kz``,
``spring[pad11].kz.scale``, ``spring[pad11].k[2]``) or viscous damping (``cz``, ``c[2]``)
becomes an :class:`~ssstack.frequency.parametric.AxisFactor`, an attachment point
(``spring[pad11].at[0]``, ``at``, ``at_a``, ``at_b``) a
:class:`~ssstack.frequency.parametric.PointShift`, a body's ``density`` or ``mass`` a
:class:`~ssstack.frequency.parametric.MassFactor`. Each update gets a column function that
turns the parameter's values (a numpy array over the variants) into the update's factor or
shift, computed from the value as written in the file, as :func:`keypaths.apply_change`
changes it. Anything else (stiffness models' own parameters, templates, extensions,
measurement effects, loss factors, flexible bodies, the ``hinf`` metric...) is refused with
the reason, and the sweep rebuilds every variant from its file data instead.
"""

from __future__ import annotations

import copy
import re
from dataclasses import dataclass

import numpy as np

from ..frequency.assembly import assemble
from ..frequency.parametric import AxisFactor, MassFactor, ParametricAssembly, PointShift
from ..io.stackfile import stack_from_dict
from ..model import units
from ..model.errors import SsstackError
from .keypaths import locate, read_value

_AXIS = {"x": 0, "y": 1, "z": 2}
_SPRING = re.compile(r"^spring\[([^\]]+)\]$")
_BODY = re.compile(r"^body\[([^\]]+)\]$")
_STIFF = re.compile(r"^(k|c)([xyz]?)(?:\[(\d)\])?$")
_POINT = re.compile(r"^(at|at_a|at_b)(?:\[(\d)\])?$")


class Refused(Exception):
    """The compiled path cannot express this sweep (the message says why)."""


@dataclass(frozen=True)
class Column:
    """One update's values from one parameter's: ``kind`` factor (new / old file value) or
    shift (new - old, in m)."""

    param: int
    kind: str        # "factor" | "shift"
    how: str
    old: float       # the file's number
    unit: str
    si: float        # metres per file unit (shifts)
    key: str

    def values(self, x) -> np.ndarray:
        """The column for the parameter values ``x`` (numbers in SI, or quantity strings)."""
        new = _new_numbers(self, x)
        if self.kind == "factor":
            return new / self.old
        return (new - self.old) * self.si


def _new_numbers(c: Column, x) -> np.ndarray:
    if c.how == "scale":
        return c.old * np.asarray(x, dtype=float)
    per_unit = units.from_si(1.0, c.unit) if c.unit else 1.0
    vals = np.asarray(x, dtype=object).ravel()
    kinds = np.array([type(v) for v in vals], dtype=object) if vals.size else vals
    if all(issubclass(t, (int, float, np.floating, np.integer)) for t in set(kinds)):
        si = vals.astype(float)
    else:                                   # quantity strings: each distinct one parsed once
        text = np.array([repr(v) for v in vals])
        keys, first, inverse = np.unique(text, return_index=True, return_inverse=True)
        parsed = np.array([units.quantity(vals[i], None, f"parameter '{c.key}'", _error) for i in first], float)
        si = parsed[inverse]
    return c.old + si * per_unit if c.how == "offset" else si * per_unit


def _error(where, message):
    return SsstackError(f"{where}: {message}")


@dataclass(frozen=True)
class CompiledSweep:
    """A sweep's parametric assembly, its columns and the nominal stack."""

    stack: object
    parametric: ParametricAssembly
    columns: tuple

    def values(self, params, chunk) -> np.ndarray:
        """(n_variants, n_updates) values of the updates for the variants ``chunk``."""
        out = np.empty((len(chunk), len(self.columns)))
        given = {}
        for k in {c.param for c in self.columns}:
            x = np.array([v[params[k].name] for v in chunk], dtype=object)
            given[k] = (x, np.equal(x, None))
        for j, c in enumerate(self.columns):
            x, none = given[c.param]
            col = c.values(np.where(none, 1.0 if c.how == "scale" else 0.0, x))
            col[none] = 1.0 if c.kind == "factor" else 0.0
            out[:, j] = col
        return out


def _spring_index(stack, data, name, key):
    names = [s.name for s in stack.springs]
    file_names = [s.get("name") for s in data.get("spring", [])]
    if name not in file_names or names[:len(file_names)] != file_names:
        raise Refused(f"'{key}': spring '{name}' is not one of the file's springs in order")
    return file_names.index(name)


def _old(data, key):
    loc = locate(data, key)
    old = read_value(loc.container[loc.name], key)
    return old, loc


def _spring_updates(stack, data, name, rest, key, p, k):
    """Updates and columns of a key ``spring[NAME].<rest>``."""
    s = _spring_index(stack, data, name, key)
    spring_data = data["spring"][s]
    old, loc = _old(data, key)
    m = _POINT.match(rest)
    if m:
        ends = {"at": ("a", "b"), "at_a": ("a",), "at_b": ("b",)}[m.group(1)]
        comps = [int(m.group(2))] if m.group(2) is not None else [0, 1, 2]
        si = units.quantity(f"1 {old.unit}", None, key, _error) if old.unit else 1.0
        out = []
        for c in comps:
            if c >= len(old.numbers):
                raise SsstackError(f"parameter key '{key}': index {c} out of range")
            out.append((PointShift(s, ends, c), Column(k, "shift", p.how, old.numbers[c], old.unit, si, key)))
        return out
    parts = rest.split(".")
    m = _STIFF.match(parts[0])
    if not m or (m.group(2) and m.group(3)) or len(parts) > 2 or (len(parts) == 2 and parts[1] != "scale"):
        raise Refused(f"'{key}' is not a spring stiffness, damping or attachment point")
    if "pad" in spring_data:
        raise Refused(f"'{key}': spring '{name}' takes its stiffness from its pad geometry")
    axes = [_AXIS[m.group(2)]] if m.group(2) else ([int(m.group(3))] if m.group(3) else None)
    if axes is None or axes[0] > 2:
        raise Refused(f"'{key}': name one axis (kx, ky, kz or k[i])")
    value = spring_data[parts[0][:2] if m.group(2) else m.group(1)]
    if m.group(3):
        value = value[axes[0]]
    if len(parts) == 1 and isinstance(value, dict):
        raise SsstackError(f"parameter key '{key}': {value!r} is not a number, quantity or vector")
    x0 = _number(old, loc, key)
    term = "k" if m.group(1) == "k" else "c"
    return [(AxisFactor((3 * s + axes[0],), term), Column(k, "factor", p.how, x0, old.unit, 1.0, key))]


def _number(old, loc, key) -> float:
    """The file's number a factor multiplies: a scalar, or the component of a vector."""
    if old.is_vector and loc.component is None:
        raise Refused(f"'{key}': a whole vector cannot be scaled as one factor")
    x0 = old.numbers[loc.component if loc.component is not None else 0]
    if x0 == 0:
        raise Refused(f"'{key}': zero in the file, so a change is not a factor of it")
    return x0


def _body_updates(stack, data, name, rest, key, p, k):
    if data.get("extension"):
        raise Refused(f"'{key}': the stack's extensions change its bodies")
    bodies = [b.get("name") for b in data.get("body", [])]
    if [b.name for b in stack.bodies] != bodies:
        raise Refused(f"'{key}': the bodies are not the file's bodies in order")
    d = data["body"][bodies.index(name)]
    shape = d.get("shape")
    if rest not in ("density", "mass") or (shape is None and rest == "density"):
        raise Refused(f"'{key}' is not a body's mass or density")
    if isinstance(shape, dict) and shape.get("type") == "composite":
        raise Refused(f"'{key}': a composite body")
    old, loc = _old(data, key)
    return [(MassFactor(bodies.index(name), translation_only=shape is None),
             Column(k, "factor", p.how, _number(old, loc, key), old.unit, 1.0, key))]


def _key_updates(stack, data, key, p, k):
    head, _, rest = key.partition(".")
    m = _SPRING.match(head)
    if m and rest:
        return _spring_updates(stack, data, m.group(1), rest, key, p, k)
    m = _BODY.match(head)
    if m and rest:
        return _body_updates(stack, data, m.group(1), rest, key, p, k)
    raise Refused(f"'{key}' changes more than a spring's stiffness, damping or point, or a body's mass")


#: The metric kinds :mod:`ssstack.studies.batch` computes from one batched solve.
_BATCHED_METRICS = frozenset({"worst_case", "tf_magnitude", "noise_rms", "mode_frequency"})


def _check_stack(stack, asm):
    if asm.n != 6 * len(stack.bodies) + 3 * len(stack.nodes) or getattr(stack, "flexible_bodies", ()):
        raise Refused("the stack has DOFs beyond rigid bodies and nodes (e.g. flexible bodies)")


def compile_sweep(base_data: dict, params: tuple, metrics: tuple) -> CompiledSweep:
    """The compiled sweep, or :class:`Refused` (with the reason) if some parameter, metric or
    the stack itself is beyond what the parametric assembly expresses."""
    for m in metrics:
        if m["kind"] == "hinf":
            raise Refused(f"metric '{m['name']}' (hinf) refines its peak by further solves of each variant")
        if m.get("measured", False):
            raise Refused(f"metric '{m['name']}' is measured (the stack's [[measurement]] effects applied)")
        if m["kind"] not in _BATCHED_METRICS:
            raise Refused(f"metric '{m['name']}' ({m['kind']}) is not computed by the batch")
    data = copy.deepcopy(base_data)
    stack = stack_from_dict(copy.deepcopy(base_data), "variant")
    asm = assemble(stack)
    _check_stack(stack, asm)
    if stack.nodes and any(m["kind"] == "mode_frequency" for m in metrics):
        raise Refused("the modes of a stack with massless nodes need a condensation the batch does not do")
    updates, columns, seen = [], [], set()
    for k, p in enumerate(params):
        for key in (p.key if isinstance(p.key, (list, tuple)) else [p.key]):
            if key in seen:
                raise Refused(f"'{key}' is changed by more than one parameter")
            seen.add(key)
            for u, c in _key_updates(stack, data, key, p, k):
                updates.append(u)
                columns.append(c)
    return CompiledSweep(stack, ParametricAssembly(stack, asm, updates), tuple(columns))
