"""Stack-file springs (``[[spring]]``, ``[spring_type]``): ends, attachment points, axes,
stiffness models (``[stiffness]``) and pads given by their geometry (``[spring.pad]``).

Stiffness models are read by the one model parser, :func:`elastomers.serialize.parse_model`,
with this file's quantities (:class:`FileQuantities`). A pad's geometry is checked by
:meth:`elastomers.pad_fe.PadGeometry.from_dimensions` and becomes stiffness models by the
pad finite-element solve (:func:`pad_models`; see :mod:`ssstack.io.stackfile`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

from elastomers.models import Constant, StiffnessModel
from elastomers.serialize import ModelSpecError, parse_model
from elastomers.viton import viton_table

from ...model.stack import Axis, Spring
from .reader import FileReader

_AXIS_KEYS = {"k", "kx", "ky", "kz", "c", "cx", "cy", "cz", "eta", "eta_x", "eta_y", "eta_z"}
#: The keys of a ``[[spring]]`` table.
SPRING_KEYS = {"name", "between", "at", "at_a", "at_b", "frame", "type", "pad"} | _AXIS_KEYS
_PAD_KEYS = {"shape", "height", "diameter", "d_bottom", "d_top", "width", "depth", "hole", "E", "nu", "mesh",
             "frequency_dependence"}
_PAD_LENGTHS = ("height", "diameter", "d_bottom", "d_top", "width", "depth", "hole")


# -- stiffness models ---------------------------------------------------------------
def read_stiffness(r: FileReader, value, key: str) -> StiffnessModel:
    """A stiffness value: a quantity (a constant), ``{ref = NAME}`` or a model table, each
    with an optional ``scale``."""
    if not isinstance(value, dict):
        return Constant(r.q(value, "stiffness", key))
    scale = 1.0
    if "scale" in value:
        scale = r.positive(r.q(value["scale"], "dimensionless", f"{key}.scale"), f"{key}.scale")
    body = {k: v for k, v in value.items() if k != "scale"}
    if "ref" in body:
        r.keys(body, {"ref"}, key)
        name = body["ref"]
        if not isinstance(name, str) or name not in r.models:
            known = ", ".join(sorted(r.models)) or "none defined"
            raise r.error(f"{key}.ref", f"stiffness '{name}' is not defined under [stiffness] ({known})")
        model = r.models[name]
    else:
        model = read_model(r, body, key)
    return model.scaled(scale) if scale != 1.0 else model


def read_model(r: FileReader, d: dict, key: str) -> StiffnessModel:
    """A model description (``{model = KIND, ...}``, default constant) by the one parser,
    :func:`elastomers.serialize.parse_model`; this file's quantities converted to SI."""
    try:
        return parse_model(d, FileQuantities(r), key, default_kind="constant")
    except ModelSpecError as exc:
        raise r.error(exc.key, exc.message) from None


@dataclass(frozen=True)
class FileQuantities:
    """:class:`elastomers.serialize.Quantities` of a stack file: quantities with units
    (:mod:`ssstack.model.units`), nested models as any stiffness value (``ref``, ``scale``)."""

    reader: FileReader

    def scalar(self, value, kind: str, key: str) -> float:
        return self.reader.q(value, kind, key)

    def vector(self, value, kind: str, key: str, length: int) -> tuple[float, ...]:
        return self.reader.vec(value, kind, key, length)

    def model(self, value, key: str) -> StiffnessModel:
        return read_stiffness(self.reader, value, key)


def read_models(r: FileReader, data: dict) -> FileReader:
    """``r`` with the file's ``[stiffness]`` models (each may refer to the ones before it)."""
    for name, md in r.table(data.get("stiffness", {}), "stiffness").items():
        r = r.with_model(name, read_stiffness(r, r.table(md, f"stiffness.{name}"), f"stiffness.{name}"))
    return r


def read_templates(r: FileReader, data: dict) -> FileReader:
    """``r`` with the file's ``[spring_type]`` tables (spring keys but ``type`` and ``name``)."""
    templates = {}
    for name, td in r.table(data.get("spring_type", {}), "spring_type").items():
        td = r.table(td, f"spring_type.{name}")
        r.keys(td, SPRING_KEYS - {"type", "name"}, f"spring_type.{name}")
        templates[name] = td
    return r.with_templates(templates)


# -- springs --------------------------------------------------------------------------
def read_spring(r: FileReader, d: dict, key: str, ends: set) -> Spring:
    """A spring between two of ``ends`` (bodies and nodes) or the ground."""
    d = _with_type(r, d, key)
    r.keys(d, SPRING_KEYS, key)
    name = r.string(d, "name", key)
    key = f"{key} '{name}'"
    a, b = r.ends(d, key, ends, "expected two body names, e.g. [\"ground\", \"table\"]",
                  f"bodies and nodes: {', '.join(sorted(ends))}, or 'ground'")
    pa, pb = _points(r, d, key)
    pad_k = read_pad(r, d["pad"], f"{key}.pad", d) if "pad" in d else None
    axes = tuple(_axis(r, d, i, key, pad_k) for i in range(3))
    frame = r.matrix(d["frame"], "dimensionless", f"{key}.frame") if "frame" in d else None
    return r.build(key, Spring, name, a, b, pa, pb, axes, frame)


def _with_type(r: FileReader, d: dict, key: str) -> dict:
    """The spring's table over its ``[spring_type]`` (if it names one)."""
    if "type" not in d:
        return d
    t = d["type"]
    if not isinstance(t, str) or t not in r.templates:
        known = ", ".join(sorted(r.templates)) or "none defined"
        raise r.error(f"{key}.type", f"spring type {t!r} is not defined under [spring_type] ({known})")
    return {**r.templates[t], **{k: v for k, v in d.items() if k != "type"}}


def _points(r: FileReader, d: dict, key: str):
    """The attachment points on the two ends: ``at``, or ``at_a`` and ``at_b``."""
    if "at" in d:
        if "at_a" in d or "at_b" in d:
            raise r.error(f"{key}.at", "give at, or at_a and at_b")
        pa = r.vec(d["at"], "length", f"{key}.at")
        return pa, pa
    if "at_a" in d and "at_b" in d:
        return r.vec(d["at_a"], "length", f"{key}.at_a"), r.vec(d["at_b"], "length", f"{key}.at_b")
    raise r.error(f"{key}.at", "missing (the attachment point, or at_a and at_b)")


def _axis(r: FileReader, d: dict, i: int, key: str, pad_k) -> Axis:
    """Axis ``i`` (x, y, z) of the spring: stiffness (or the pad's), damping, loss factor."""
    ax = "xyz"[i]
    k = axis_value(r, d, "k", f"k{ax}", i, key)
    if pad_k is not None:
        k = None
    c = axis_value(r, d, "c", f"c{ax}", i, key)
    eta = axis_value(r, d, "eta", f"eta_{ax}", i, key)
    stiff = read_stiffness(r, k[0], k[1]) if k else (pad_k[i] if pad_k else Constant(0.0))
    damp = r.q(c[0], "damping", c[1]) if c else 0.0
    loss = r.q(eta[0], "dimensionless", eta[1]) if eta else 0.0
    for v, given in ((damp, c), (loss, eta)):
        if v < 0:
            raise r.error(given[1], f"must be >= 0, got {v}")
    return Axis(stiff, damp, loss)


def axis_value(r: FileReader, d: dict, all_key: str, one_key: str, i: int, key: str):
    """``(value, key path)`` for axis ``i`` from ``kx``-style or ``k = [x, y, z]``-style keys,
    or None."""
    if one_key in d:
        if all_key in d:
            raise r.error(f"{key}.{one_key}", f"given both '{all_key}' and '{one_key}'")
        return d[one_key], f"{key}.{one_key}"
    if all_key in d:
        v = d[all_key]
        if not isinstance(v, list) or len(v) != 3:
            raise r.error(f"{key}.{all_key}", "expected a list of 3 values (x, y, z axes)")
        return v[i], f"{key}.{all_key}[{i}]"
    return None


# -- pads ------------------------------------------------------------------------------
def read_pad(r: FileReader, value, key: str, spring: dict):
    """Stiffness models (x, y, z) of a pad from its geometry and material: shear on the
    spring's local x and y, axial on z (``elastomers.pad_fe``).

    The geometry is checked by :meth:`elastomers.pad_fe.PadGeometry.from_dimensions` (the
    rule the ``ssstack pad`` command uses too). Reading a stack file runs a finite-element
    solve here (see :mod:`ssstack.io.stackfile`): :func:`pad_models`."""
    from elastomers.pad_fe import PadDimensionError, PadError, PadGeometry

    if not isinstance(value, dict):
        raise r.error(key, "expected a table: {shape, height, diameter | d_bottom, d_top | width, depth, E, nu}")
    for k in ("k", "kx", "ky", "kz"):
        if k in spring:
            raise r.error(f"{key[:-4]}.{k}", "give either a pad (stiffness from geometry) or k")
    r.keys(value, _PAD_KEYS, key)
    for k in ("shape", "height", "E", "nu"):
        if k not in value:
            raise r.error(f"{key}.{k}", "missing (a pad needs shape, height, E and nu, and its sizes)")
    lengths = {k: r.q(value[k], "length", f"{key}.{k}") for k in _PAD_LENGTHS if k in value}
    E = r.q(value["E"], "pressure", f"{key}.E")
    nu = r.q(value["nu"], "dimensionless", f"{key}.nu")
    mesh = value.get("mesh", None)
    if mesh is not None and (not isinstance(mesh, int) or isinstance(mesh, bool) or not 2 <= mesh <= 200):
        raise r.error(f"{key}.mesh", f"expected an integer from 2 to 200 (elements through the height), got {mesh!r}")
    try:
        geom = PadGeometry.from_dimensions(str(value["shape"]), **lengths)
        return pad_models(r, geom, E, nu, mesh, value.get("frequency_dependence", "none"), key)
    except PadDimensionError as exc:
        raise r.error(f"{key}.{exc.dimension}", exc.describe()) from None
    except PadError as exc:
        raise r.error(key, str(exc)) from None


def pad_models(r: FileReader, geom, E: float, nu: float, mesh: int | None, dep, key: str):
    """The pad's (x, y, z) stiffness models: its frequency dependence checked first, then
    the finite-element solve (cached by geometry in :mod:`elastomers.pad_fe`)."""
    from elastomers.pad_fe import pad_stiffness

    law = pad_dependence(r, dep, f"{key}.frequency_dependence")
    ps = pad_stiffness(geom, E, nu, mesh=mesh)
    return law(ps.k_shear), law(ps.k_shear), law(ps.k_axial)


class _ScaledTo(NamedTuple):
    """A model normalised at DC: ``k -> base * (k / k0)``."""

    base: StiffnessModel
    k0: float

    def __call__(self, k: float) -> StiffnessModel:
        return self.base.scaled(k / self.k0)


def pad_dependence(r: FileReader, dep, key: str) -> Callable[[float], StiffnessModel]:
    """How a pad's DC stiffness ``k`` becomes its model: ``k -> StiffnessModel``."""
    if dep == "none":
        return Constant
    if dep == "viton-table1":
        return viton_table
    if isinstance(dep, dict) and set(dep) == {"ref"}:
        base = read_stiffness(r, dep, key)
        k0 = abs(base.dc())
        if not k0 > 0:
            raise r.error(key, "the referenced model has zero DC stiffness")
        return _ScaledTo(base, k0)
    raise r.error(key, f"expected 'none', 'viton-table1' or {{ref = NAME}} (a [stiffness] model, "
                       f"normalised at DC), got {dep!r}")
