"""Stack files: TOML a person writes by hand, with units on any quantity.

See ``docs/stack-files.md`` for the format. :func:`read_stack` and
:func:`write_stack` round-trip exactly (the writer emits SI numbers with full
precision). Every error names the file, the key path and what was expected.
No eval, no pickle: TOML is parsed by :mod:`tomllib` and quantities by pint's
unit parser.

Stiffness models are parsed by the one model parser, :func:`elastomers.serialize.parse_model`
(the reader converts the file's quantities to SI and names the file and key in errors) and
written by :func:`elastomers.serialize.model_to_dict`.

A spring given by a pad's geometry (``[spring.pad]``) costs a finite-element solve when the
file is read (``_Reader.pad_models`` calls :func:`elastomers.pad_fe.pad_stiffness`): the stack
holds stiffness models, not geometry, so the file's pads become numbers here, once. The
solve takes a fraction of a second on the default axisymmetric mesh (cylinders, cones) and
several seconds on the 3D one (blocks, pyramids); results are cached by geometry, Poisson
ratio and mesh (an ``lru_cache`` in :mod:`elastomers.pad_fe`), so reading the same file
again, or many springs with the same pad, solves once. A file without ``pad`` tables never
solves; to skip the solve, give the spring's ``k`` (e.g. from ``ssstack pad --json``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from elastomers.models import Constant, StiffnessModel
from elastomers.serialize import ModelSpecError, check_keys, model_to_dict, parse_model
from elastomers.viton import viton_table

from ..model import units
from ..model.errors import SsstackError, StackError, StackFileError
from ..model.geometry import AXIS_VECTORS, DOF_NAMES
from .atomic import atomic_write
from ..model.stack import (GROUND, Actuator, Axis, Body, ControlSensor, GroundMotion, Node, NoiseASD, PointLoad,
                    Sensor, Spring, Stack, TransferFunction)
from ..model.shapes import Box, Composite, Horseshoe

_TOP_KEYS = {"stack", "stiffness", "spring_type", "body", "node", "spring", "excitation", "sensor", "measurement",
             "extension", "actuator", "control_sensor"}
_STACK_KEYS = {"name", "description", "notes", "ground_reference", "tfs"}
_BODY_KEYS = {"name", "mass", "cm", "inertia", "shape", "density", "outline"}
_AXIS_KEYS = {"k", "kx", "ky", "kz", "c", "cx", "cy", "cz", "eta", "eta_x", "eta_y", "eta_z"}
_SPRING_KEYS = {"name", "between", "at", "at_a", "at_b", "frame", "type", "pad"} | _AXIS_KEYS
_PAD_KEYS = {"shape", "height", "diameter", "d_bottom", "d_top", "width", "depth", "hole", "E", "nu", "mesh",
             "frequency_dependence"}
_EXC_KEYS = {"name", "ground", "body", "at", "force", "moment", "uff"}
_SENSOR_KEYS = {"name", "body", "dof", "at", "direction", "rotation", "quantity", "uff"}
_ACTUATOR_KEYS = {"name", "between", "at", "direction", "force_limit"}
_CONTROL_SENSOR_KEYS = {"name", "body", "at", "direction", "quantity", "relative_to", "noise"}
_NOISE_KIND = {"displacement": "length", "velocity": "velocity", "acceleration": "acceleration"}


class _Reader:
    """Reads one stack file's data, keeping the file name for error messages."""

    def __init__(self, source: str):
        self.source = source
        self.models: dict[str, StiffnessModel] = {}
        self.templates: dict[str, dict] = {}

    def error(self, key: str, message: str) -> StackFileError:
        return StackFileError(self.source, key, message)

    # -- generic helpers -------------------------------------------------
    def table(self, value, key: str) -> dict:
        if not isinstance(value, dict):
            raise self.error(key, f"expected a table, got {type(value).__name__}")
        return value

    def keys(self, d: dict, allowed: set, key: str):
        try:
            check_keys(d, allowed, key)
        except ModelSpecError as exc:
            raise self.error(exc.key, exc.message) from None

    def string(self, d: dict, k: str, key: str, default=None) -> str:
        if k not in d:
            if default is None:
                raise self.error(f"{key}.{k}", "missing (expected a string)")
            return default
        v = d[k]
        if not isinstance(v, str) or (default is None and not v.strip()):
            raise self.error(f"{key}.{k}", f"expected a non-empty string, got {v!r}")
        return v

    def q(self, value, kind: str, key: str) -> float:
        return units.quantity(value, kind, key, self.error)

    def vec(self, value, kind: str, key: str, length: int = 3):
        try:
            return units.vector(value, kind, length)
        except units.QuantityError as exc:
            raise self.error(key, str(exc)) from None

    def direction(self, value, key: str):
        if isinstance(value, str) and value in AXIS_VECTORS:
            return AXIS_VECTORS[value]
        v = self.vec(value, "dimensionless", key)
        if not any(v):
            raise self.error(key, "a direction must be a non-zero vector (or 'x', '-y', ...)")
        return v

    def build(self, key: str, fn, *args, **kwargs):
        try:
            return fn(*args, **kwargs)
        except StackFileError:
            raise
        except (StackError, ValueError, TypeError) as exc:
            raise self.error(key, str(exc)) from None

    # -- stiffness models ---------------------------------------------------
    def stiffness(self, value, key: str) -> StiffnessModel:
        if not isinstance(value, dict):
            return Constant(self.q(value, "stiffness", key))
        scale = 1.0
        if "scale" in value:
            scale = self.q(value["scale"], "dimensionless", f"{key}.scale")
            if not scale > 0:
                raise self.error(f"{key}.scale", f"must be positive, got {scale}")
        body = {k: v for k, v in value.items() if k != "scale"}
        if "ref" in body:
            self.keys(body, {"ref"}, key)
            name = body["ref"]
            if not isinstance(name, str) or name not in self.models:
                known = ", ".join(sorted(self.models)) or "none defined"
                raise self.error(f"{key}.ref", f"stiffness '{name}' is not defined under [stiffness] ({known})")
            model = self.models[name]
        else:
            model = self.model(body, key)
        return model.scaled(scale) if scale != 1.0 else model

    def model(self, d: dict, key: str) -> StiffnessModel:
        """A model description (``{model = KIND, ...}``, default constant) by the one parser,
        :func:`elastomers.serialize.parse_model`; this file's quantities converted to SI."""
        try:
            return parse_model(d, _FileQuantities(self), key, default_kind="constant")
        except ModelSpecError as exc:
            raise self.error(exc.key, exc.message) from None

    # -- sections -------------------------------------------------------------
    def body(self, d: dict, key: str) -> Body:
        self.keys(d, _BODY_KEYS, key)
        name = self.string(d, "name", key)
        key = f"{key} '{name}'"
        if "shape" in d:
            for k in ("cm", "inertia", "outline"):
                if k in d:
                    raise self.error(f"{key}.{k}", "give either a shape (CM and inertia from it) or cm and inertia")
            shape = self.shape(d["shape"], f"{key}.shape")
            mass = self.q(d["mass"], "mass", f"{key}.mass") if "mass" in d else None
            density = self.q(d["density"], "density", f"{key}.density") if "density" in d else None
            if mass is not None and density is not None:
                raise self.error(f"{key}.density", "give mass or density, not both")
            if mass is None and density is None and not isinstance(shape, Composite):
                raise self.error(f"{key}.mass", "missing (give the mass or the density)")
            for v, k in ((mass, "mass"), (density, "density")):
                if v is not None and not v > 0:
                    raise self.error(f"{key}.{k}", f"must be positive, got {v}")
            return self.build(key, Body.from_shape, name, shape, mass=mass, density=density)
        for k in ("mass", "cm", "inertia"):
            if k not in d:
                raise self.error(f"{key}.{k}", "missing (a body needs mass, cm and inertia, or a shape)")
        if "density" in d:
            raise self.error(f"{key}.density", "density needs a shape")
        mass = self.q(d["mass"], "mass", f"{key}.mass")
        if not mass > 0:
            raise self.error(f"{key}.mass", f"must be positive, got {mass}")
        cm = self.vec(d["cm"], "length", f"{key}.cm")
        J = d["inertia"]
        if isinstance(J, list) and len(J) == 3 and not any(isinstance(r, (list, str)) for r in J) or (
                isinstance(J, str) and not J.strip().startswith("[[")):
            diag = self.vec(J, "inertia", f"{key}.inertia")
            inertia = tuple(tuple(diag[i] if i == j else 0.0 for j in range(3)) for i in range(3))
        else:
            try:
                inertia = units.matrix(J, "inertia")
            except units.QuantityError as exc:
                raise self.error(f"{key}.inertia", str(exc)) from None
        outline = self.shape(d["outline"], f"{key}.outline") if "outline" in d else None
        return self.build(key, Body, name, mass, cm, inertia, outline)

    def shape(self, d, key: str):
        d = self.table(d, key)
        kind = d.get("type")
        if kind in ("box", "plate"):
            self.keys(d, {"type", "size", "center"}, key)
            if "size" not in d:
                raise self.error(f"{key}.size", "missing (edge lengths along x, y, z)")
            size = self.vec(d["size"], "length", f"{key}.size")
            center = self.vec(d.get("center", [0, 0, 0]), "length", f"{key}.center")
            return self.build(key, Box, size, center)
        if kind == "horseshoe":
            self.keys(d, {"type", "outer", "width", "thickness", "open", "center"}, key)
            for k in ("outer", "width", "thickness"):
                if k not in d:
                    raise self.error(f"{key}.{k}", "missing (a horseshoe needs outer, width and thickness)")
            return self.build(key, Horseshoe, self.q(d["outer"], "length", f"{key}.outer"),
                              self.q(d["width"], "length", f"{key}.width"),
                              self.q(d["thickness"], "length", f"{key}.thickness"),
                              d.get("open", "+x"),
                              self.vec(d.get("center", [0, 0, 0]), "length", f"{key}.center"))
        if kind == "composite":
            self.keys(d, {"type", "parts"}, key)
            parts = d.get("parts")
            if not isinstance(parts, list) or not parts:
                raise self.error(f"{key}.parts", "expected a non-empty list of shapes with a density")
            out = []
            for i, p in enumerate(parts):
                pk = f"{key}.parts[{i}]"
                p = dict(self.table(p, pk))
                if "density" not in p:
                    raise self.error(f"{pk}.density", "missing (each part of a composite needs a density)")
                rho = self.q(p.pop("density"), "density", f"{pk}.density")
                if not rho > 0:
                    raise self.error(f"{pk}.density", f"must be positive, got {rho}")
                out.append((self.shape(p, pk), rho))
            return Composite(tuple(out))
        raise self.error(f"{key}.type", f"unknown shape {kind!r}; expected box, plate, horseshoe or composite")

    def spring(self, d: dict, key: str, bodies: set) -> Spring:
        if "type" in d:
            t = d["type"]
            if not isinstance(t, str) or t not in self.templates:
                known = ", ".join(sorted(self.templates)) or "none defined"
                raise self.error(f"{key}.type", f"spring type {t!r} is not defined under [spring_type] ({known})")
            d = {**self.templates[t], **{k: v for k, v in d.items() if k != "type"}}
        self.keys(d, _SPRING_KEYS, key)
        name = self.string(d, "name", key)
        key = f"{key} '{name}'"
        between = d.get("between")
        if not (isinstance(between, list) and len(between) == 2 and all(isinstance(b, str) for b in between)):
            raise self.error(f"{key}.between", "expected two body names, e.g. [\"ground\", \"table\"]")
        for b in between:
            if b != GROUND and b not in bodies:
                raise self.error(f"{key}.between", f"body '{b}' is not defined "
                                                   f"(bodies and nodes: {', '.join(sorted(bodies))}, or 'ground')")
        if "at" in d:
            if "at_a" in d or "at_b" in d:
                raise self.error(f"{key}.at", "give at, or at_a and at_b")
            pa = pb = self.vec(d["at"], "length", f"{key}.at")
        elif "at_a" in d and "at_b" in d:
            pa = self.vec(d["at_a"], "length", f"{key}.at_a")
            pb = self.vec(d["at_b"], "length", f"{key}.at_b")
        else:
            raise self.error(f"{key}.at", "missing (the attachment point, or at_a and at_b)")
        pad_k = self.pad(d["pad"], f"{key}.pad", d) if "pad" in d else None
        axes = []
        for i, ax in enumerate("xyz"):
            k = self.axis_value(d, "k", f"k{ax}", i, key)
            if pad_k is not None:
                k = None
            c = self.axis_value(d, "c", f"c{ax}", i, key)
            eta = self.axis_value(d, "eta", f"eta_{ax}", i, key)
            stiff = self.stiffness(k[0], k[1]) if k else (pad_k[i] if pad_k else Constant(0.0))
            damp = self.q(c[0], "damping", c[1]) if c else 0.0
            loss = self.q(eta[0], "dimensionless", eta[1]) if eta else 0.0
            for v, (kk, what) in ((damp, c or ("", "")), (loss, eta or ("", ""))):
                if v < 0:
                    raise self.error(what, f"must be >= 0, got {v}")
            axes.append(Axis(stiff, damp, loss))
        frame = None
        if "frame" in d:
            try:
                frame = units.matrix(d["frame"], "dimensionless")
            except units.QuantityError as exc:
                raise self.error(f"{key}.frame", str(exc)) from None
        return self.build(key, Spring, name, between[0], between[1], pa, pb, tuple(axes), frame)

    def pad(self, value, key: str, spring: dict):
        """Stiffness models (x, y, z) of a pad from its geometry and material: shear on the
        spring's local x and y, axial on z (``elastomers.pad_fe``).

        The geometry is checked by :meth:`elastomers.pad_fe.PadGeometry.from_dimensions` (the
        rule the ``ssstack pad`` command uses too). Reading a stack file runs a finite-element
        solve here (see the module's docstring): :meth:`pad_models`."""
        from elastomers.pad_fe import PadDimensionError, PadError, PadGeometry

        if not isinstance(value, dict):
            raise self.error(key, "expected a table: {shape, height, diameter | d_bottom, d_top | width, depth, E, nu}")
        for k in ("k", "kx", "ky", "kz"):
            if k in spring:
                raise self.error(f"{key[:-4]}.{k}", "give either a pad (stiffness from geometry) or k")
        self.keys(value, _PAD_KEYS, key)
        for k in ("shape", "height", "E", "nu"):
            if k not in value:
                raise self.error(f"{key}.{k}", "missing (a pad needs shape, height, E and nu, and its sizes)")
        L = {k: self.q(value[k], "length", f"{key}.{k}") for k in ("height", "diameter", "d_bottom", "d_top", "width",
                                                                  "depth", "hole") if k in value}
        E = self.q(value["E"], "pressure", f"{key}.E")
        nu = self.q(value["nu"], "dimensionless", f"{key}.nu")
        mesh = value.get("mesh", None)
        if mesh is not None and (not isinstance(mesh, int) or isinstance(mesh, bool) or not 2 <= mesh <= 200):
            raise self.error(f"{key}.mesh", f"expected an integer from 2 to 200 (elements through the height), got {mesh!r}")
        try:
            geom = PadGeometry.from_dimensions(str(value["shape"]), **L)
            return self.pad_models(geom, E, nu, mesh, value.get("frequency_dependence", "none"), key)
        except PadDimensionError as exc:
            raise self.error(f"{key}.{exc.dimension}", exc.describe()) from None
        except PadError as exc:
            raise self.error(key, str(exc)) from None

    def pad_models(self, geom, E: float, nu: float, mesh: int | None, dep, key: str):
        """The pad's (x, y, z) stiffness models: its frequency dependence checked first, then
        the finite-element solve (cached by geometry in :mod:`elastomers.pad_fe`)."""
        from elastomers.pad_fe import pad_stiffness

        law = self.pad_dependence(dep, f"{key}.frequency_dependence")
        ps = pad_stiffness(geom, E, nu, mesh=mesh)
        return law(ps.k_shear), law(ps.k_shear), law(ps.k_axial)

    def pad_dependence(self, dep, key: str):
        """How a pad's DC stiffness ``k`` becomes its model: ``k -> StiffnessModel``."""
        if dep == "none":
            return Constant
        if dep == "viton-table1":
            return viton_table
        if isinstance(dep, dict) and set(dep) == {"ref"}:
            base = self.stiffness(dep, key)
            k0 = abs(base.dc())
            if not k0 > 0:
                raise self.error(key, "the referenced model has zero DC stiffness")
            return lambda k: base.scaled(k / k0)
        raise self.error(key, f"expected 'none', 'viton-table1' or {{ref = NAME}} (a [stiffness] model, "
                              f"normalised at DC), got {dep!r}")

    def axis_value(self, d, all_key, one_key, i, key):
        """The value for axis ``i`` from ``kx``-style or ``k = [x, y, z]``-style keys."""
        if one_key in d:
            if all_key in d:
                raise self.error(f"{key}.{one_key}", f"given both '{all_key}' and '{one_key}'")
            return d[one_key], f"{key}.{one_key}"
        if all_key in d:
            v = d[all_key]
            if not isinstance(v, list) or len(v) != 3:
                raise self.error(f"{key}.{all_key}", "expected a list of 3 values (x, y, z axes)")
            return v[i], f"{key}.{all_key}[{i}]"
        return None

    def excitation(self, d: dict, key: str, bodies: set):
        return self._with_uff(self._excitation({k: v for k, v in d.items() if k != "uff"}, key, bodies), d, key)

    def sensor(self, d: dict, key: str, bodies: dict):
        return self._with_uff(self._sensor({k: v for k, v in d.items() if k != "uff"}, key, bodies), d, key)

    def _with_uff(self, obj, d, key):
        if "uff" not in d:
            return obj
        import dataclasses
        return self.build(f"{key} '{obj.name}'.uff", dataclasses.replace, obj, uff=d["uff"])

    def _excitation(self, d: dict, key: str, bodies: set):
        self.keys(d, _EXC_KEYS, key)
        name = self.string(d, "name", key)
        key = f"{key} '{name}'"
        if "ground" in d:
            self.keys(d, {"name", "ground"}, key)
            dof = d["ground"]
            if dof not in DOF_NAMES:
                raise self.error(f"{key}.ground", f"expected one of {', '.join(DOF_NAMES)}, got {dof!r}")
            return GroundMotion(name, dof)
        body = self.string(d, "body", key)
        if body not in bodies:
            raise self.error(f"{key}.body", f"body '{body}' is not defined ({', '.join(sorted(bodies))})")
        if ("force" in d) == ("moment" in d):
            raise self.error(key, "give 'ground', or a body with 'force' or 'moment' (a direction)")
        kind = "force" if "force" in d else "moment"
        direction = self.direction(d[kind], f"{key}.{kind}")
        if "at" not in d and kind == "force":
            raise self.error(f"{key}.at", "missing (the point where the force acts)")
        point = self.vec(d.get("at", [0, 0, 0]), "length", f"{key}.at")
        return self.build(key, PointLoad, name, body, point, direction, kind)

    def _sensor(self, d: dict, key: str, bodies: dict):
        self.keys(d, _SENSOR_KEYS, key)
        name = self.string(d, "name", key)
        key = f"{key} '{name}'"
        bname = self.string(d, "body", key)
        if bname not in bodies:
            raise self.error(f"{key}.body", f"body '{bname}' is not defined ({', '.join(sorted(bodies))})")
        quantity = d.get("quantity", "displacement")
        if quantity not in ("displacement", "velocity", "acceleration"):
            raise self.error(f"{key}.quantity", f"expected displacement, velocity or acceleration, got {quantity!r}")
        given = [k for k in ("dof", "direction", "rotation") if k in d]
        if len(given) != 1:
            raise self.error(key, "give exactly one of 'dof', 'direction' (with 'at') or 'rotation'")
        if "dof" in d:
            if "at" in d:
                raise self.error(f"{key}.at", "a dof sensor reads the body's CM; give 'direction' for a point")
            if d["dof"] not in DOF_NAMES:
                raise self.error(f"{key}.dof", f"expected one of {', '.join(DOF_NAMES)}, got {d['dof']!r}")
            return Sensor.dof(name, bodies[bname], d["dof"], quantity)
        if "rotation" in d:
            if "at" in d:
                raise self.error(f"{key}.at", "a rotation is the same at every point; remove 'at'")
            axis = self.direction(d["rotation"], f"{key}.rotation")
            return self.build(key, Sensor, name, bname, "rotation", bodies[bname].cm, axis, quantity)
        if "at" not in d:
            raise self.error(f"{key}.at", "missing (the point whose motion is sensed)")
        point = self.vec(d["at"], "length", f"{key}.at")
        direction = self.direction(d["direction"], f"{key}.direction")
        return self.build(key, Sensor, name, bname, "point", point, direction, quantity)

    def actuator(self, d: dict, key: str, bodies: set) -> Actuator:
        self.keys(d, _ACTUATOR_KEYS, key)
        name = self.string(d, "name", key)
        key = f"{key} '{name}'"
        between = d.get("between")
        if not (isinstance(between, list) and len(between) == 2 and all(isinstance(b, str) for b in between)):
            raise self.error(f"{key}.between", "expected [body_a, body_b] (either may be 'ground'); the force "
                                               "pushes body_b along direction")
        for b in between:
            if b != GROUND and b not in bodies:
                raise self.error(f"{key}.between", f"body '{b}' is not defined ({', '.join(sorted(bodies))})")
        for k in ("at", "direction"):
            if k not in d:
                raise self.error(f"{key}.{k}", "missing")
        limit = self.q(d["force_limit"], "force", f"{key}.force_limit") if "force_limit" in d else float("inf")
        return self.build(key, Actuator, name, between[0], between[1], self.vec(d["at"], "length", f"{key}.at"),
                          self.direction(d["direction"], f"{key}.direction"), limit)

    def control_sensor(self, d: dict, key: str, bodies: set) -> ControlSensor:
        self.keys(d, _CONTROL_SENSOR_KEYS, key)
        name = self.string(d, "name", key)
        key = f"{key} '{name}'"
        body = self.string(d, "body", key)
        ref = d.get("relative_to")
        for k, b in (("body", body), ("relative_to", ref)):
            if b is not None and b not in bodies and not (k == "relative_to" and b == GROUND):
                raise self.error(f"{key}.{k}", f"body '{b}' is not defined ({', '.join(sorted(bodies))})")
        quantity = d.get("quantity", "displacement" if ref is not None else "velocity")
        if quantity not in _NOISE_KIND:
            raise self.error(f"{key}.quantity", f"expected displacement, velocity or acceleration, got {quantity!r}")
        for k in ("at", "direction"):
            if k not in d:
                raise self.error(f"{key}.{k}", "missing")
        noise = NoiseASD()
        if "noise" in d:
            nd = d["noise"]
            nd = nd if isinstance(nd, dict) else {"level": nd}
            self.keys(nd, {"level", "corner", "slope"}, f"{key}.noise")
            level = nd.get("level", 0.0)
            if isinstance(level, str):
                level = level.replace("/rtHz", "").replace("/sqrt(Hz)", "")
            noise = self.build(f"{key}.noise", NoiseASD,
                               self.q(level, _NOISE_KIND[quantity], f"{key}.noise.level (per rtHz)"),
                               self.q(nd.get("corner", 0.0), "frequency", f"{key}.noise.corner"),
                               self.q(nd.get("slope", 1.0), "dimensionless", f"{key}.noise.slope"))
        return self.build(key, ControlSensor, name, body, self.vec(d["at"], "length", f"{key}.at"),
                          self.direction(d["direction"], f"{key}.direction"), quantity, ref, noise)

    def tfs(self, value, key: str):
        if not isinstance(value, list):
            raise self.error(key, "expected a list of 'sensor/excitation' strings or {name, tf} tables")
        out = []
        for i, t in enumerate(value):
            k = f"{key}[{i}]"
            if isinstance(t, str):
                out.append(self.build(k, TransferFunction.parse, t))
            elif isinstance(t, dict):
                self.keys(t, {"name", "tf"}, k)
                out.append(self.build(k, TransferFunction.parse, self.string(t, "tf", k), self.string(t, "name", k)))
            else:
                raise self.error(k, "expected 'sensor/excitation' or {name = ..., tf = ...}")
        return tuple(out)

    # -- the whole file ---------------------------------------------------------
    def stack(self, data) -> Stack:
        data = self.table(data, "")
        self.keys(data, _TOP_KEYS, "")
        head = self.table(data.get("stack", {}), "stack")
        self.keys(head, _STACK_KEYS, "stack")
        name = self.string(head, "name", "stack")
        description = self.string(head, "description", "stack", default="")
        notes = head.get("notes", [])
        if not isinstance(notes, list) or not all(isinstance(n, str) for n in notes):
            raise self.error("stack.notes", "expected a list of strings")
        ref = self.vec(head.get("ground_reference", [0, 0, 0]), "length", "stack.ground_reference")
        for mname, md in self.table(data.get("stiffness", {}), "stiffness").items():
            self.models[mname] = self.stiffness(self.table(md, f"stiffness.{mname}"), f"stiffness.{mname}")
        for tname, td in self.table(data.get("spring_type", {}), "spring_type").items():
            td = self.table(td, f"spring_type.{tname}")
            self.keys(td, _SPRING_KEYS - {"type", "name"}, f"spring_type.{tname}")
            self.templates[tname] = td
        bodies = [self.body(self.table(b, f"body[{i}]"), f"body[{i}]")
                  for i, b in enumerate(self.array(data, "body"))]
        names = {b.name: b for b in bodies}
        if len(names) != len(bodies):
            dup = [b.name for b in bodies if [c.name for c in bodies].count(b.name) > 1][0]
            raise self.error("body", f"body name '{dup}' is used twice")
        nodes = []
        for i, nd in enumerate(self.array(data, "node")):
            key = f"node[{i}]"
            nd = self.table(nd, key)
            self.keys(nd, {"name", "at"}, key)
            nname = self.string(nd, "name", key)
            if nname in names or nname in {n.name for n in nodes} or nname == GROUND:
                raise self.error(f"{key}.name", f"name '{nname}' is used twice (bodies and nodes share names)")
            if "at" not in nd:
                raise self.error(f"{key} '{nname}'.at", "missing (where the node is)")
            nodes.append(self.build(key, Node, nname, self.vec(nd["at"], "length", f"{key} '{nname}'.at")))
        ends = set(names) | {n.name for n in nodes}
        springs = [self.spring(self.table(s, f"spring[{i}]"), f"spring[{i}]", ends)
                   for i, s in enumerate(self.array(data, "spring"))]
        excitations = [self.excitation(self.table(e, f"excitation[{i}]"), f"excitation[{i}]", set(names))
                       for i, e in enumerate(self.array(data, "excitation"))]
        sensors = [self.sensor(self.table(s, f"sensor[{i}]"), f"sensor[{i}]", names)
                   for i, s in enumerate(self.array(data, "sensor"))]
        tfs = self.tfs(head.get("tfs", []), "stack.tfs")
        meas = []
        for i, m in enumerate(self.array(data, "measurement")):
            meas.append(self.effect(self.table(m, f"measurement[{i}]"), f"measurement[{i}]", measurement=True))
        actuators = [self.actuator(self.table(a, f"actuator[{i}]"), f"actuator[{i}]", set(names))
                     for i, a in enumerate(self.array(data, "actuator"))]
        csensors = [self.control_sensor(self.table(c, f"control_sensor[{i}]"), f"control_sensor[{i}]", set(names))
                    for i, c in enumerate(self.array(data, "control_sensor"))]
        stack = self.build("", Stack, name, tuple(bodies), tuple(springs), tuple(excitations),
                           tuple(sensors), tfs, ref, description, tuple(notes), tuple(nodes), tuple(meas),
                           tuple(actuators), tuple(csensors))
        from ..model.extensions import extend
        for i, x in enumerate(self.array(data, "extension")):
            key = f"extension[{i}]"
            eff = self.effect(self.table(x, key), key, measurement=False)
            stack = self.build(key, extend, stack, eff)
        return stack

    def effect(self, d: dict, key: str, measurement: bool):
        """A catalogue effect (:mod:`ssstack.model.extensions`): measurement ones under [[measurement]],
        physics ones under [[extension]] (applied to the stack as it is read). SI numbers."""
        from ..model.extensions import CAUSES, effect_from_dict, is_measurement

        cause = d.get("cause")
        if cause not in CAUSES:
            raise self.error(f"{key}.cause", f"expected one of {', '.join(CAUSES)}, got {cause!r}")
        cls = CAUSES[cause]
        self.keys(d, set(cls.__dataclass_fields__) | {"cause"}, key)
        if getattr(cls, "measurement", False) != measurement:
            where = "[[measurement]]" if not measurement else "[[extension]]"
            raise self.error(f"{key}.cause", f"'{cause}' is a {'measurement' if not measurement else 'physics'} "
                                             f"effect: put it under {where}")
        try:
            eff = effect_from_dict(d)
            for k, v in d.items():
                if isinstance(v, (int, float)) and not isinstance(v, bool) and not np.isfinite(v):
                    raise ValueError(f"{k} must be finite")
        except (SsstackError, ValueError) as exc:
            raise self.error(key, str(exc)) from None
        assert is_measurement(eff) == measurement
        return eff

    def array(self, data, key):
        v = data.get(key, [])
        if not isinstance(v, list):
            raise self.error(key, f"expected an array of tables ([[{key}]])")
        return v



class _FileQuantities:
    """:class:`elastomers.serialize.Quantities` of a stack file: quantities with units
    (:mod:`ssstack.model.units`), nested models as any stiffness value (``ref``, ``scale``)."""

    def __init__(self, reader: _Reader):
        self.reader = reader

    def scalar(self, value, kind: str, key: str) -> float:
        return self.reader.q(value, kind, key)

    def vector(self, value, kind: str, key: str, length: int) -> tuple[float, ...]:
        return self.reader.vec(value, kind, key, length)

    def model(self, value, key: str) -> StiffnessModel:
        return self.reader.stiffness(value, key)

def stack_from_dict(data: dict, source: str = "<dict>") -> Stack:
    """Build a :class:`Stack` from parsed stack-file data.

    Raises
    ------
    StackFileError
        Naming ``source``, the key path and what was expected.
    """
    return _Reader(source).stack(data)


def read_stack(path) -> Stack:
    """Read a stack file (TOML)."""
    from .atomic import InputFileError, parse_toml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as exc:
        raise StackFileError(str(path), "", f"cannot read the file ({exc.__class__.__name__}: {exc})") from None
    try:
        data = parse_toml(text, str(path))
    except InputFileError as exc:
        raise StackFileError(str(path), "", exc.detail) from None
    return stack_from_dict(data, str(path))


# -- writing ------------------------------------------------------------------------
def stack_to_dict(stack: Stack) -> dict:
    """The stack as stack-file data (SI numbers), read back exactly by :func:`stack_from_dict`."""
    head = {"name": stack.name}
    if stack.description:
        head["description"] = stack.description
    if stack.notes:
        head["notes"] = list(stack.notes)
    head["ground_reference"] = list(stack.ground_reference)
    tfs = []
    for t in stack.tfs:
        text = f"{t.sensor}/{t.excitation}"
        tfs.append(text if t.name == text else {"name": t.name, "tf": text})
    if tfs:
        head["tfs"] = tfs
    bodies = []
    for b in stack.bodies:
        d = {"name": b.name, "mass": b.mass, "cm": list(b.cm), "inertia": [list(r) for r in b.inertia]}
        if b.outline is not None:
            d["outline"] = b.outline.to_dict()
        bodies.append(d)
    springs = []
    for s in stack.springs:
        d = {"name": s.name, "between": [s.body_a, s.body_b]}
        if s.point_a == s.point_b:
            d["at"] = list(s.point_a)
        else:
            d["at_a"], d["at_b"] = list(s.point_a), list(s.point_b)
        for ax, a in zip("xyz", s.axes):
            d[f"k{ax}"] = model_to_dict(a.stiffness, bare_constants=True)
            if a.damping:
                d[f"c{ax}"] = a.damping
            if a.loss_factor:
                d[f"eta_{ax}"] = a.loss_factor
        if s.frame is not None:
            d["frame"] = [list(r) for r in s.frame]
        springs.append(d)
    excitations = []
    for e in stack.excitations:
        if isinstance(e, GroundMotion):
            excitations.append({"name": e.name, "ground": e.dof})
        else:
            excitations.append({"name": e.name, "body": e.body, "at": list(e.point), e.kind: list(e.direction)})
        if e.uff is not None:
            excitations[-1]["uff"] = list(e.uff)
    sensors = []
    for s in stack.sensors:
        d = {"name": s.name, "body": s.body}
        if s.kind == "rotation":
            d["rotation"] = list(s.direction)
        else:
            d["at"], d["direction"] = list(s.point), list(s.direction)
        if s.quantity != "displacement":
            d["quantity"] = s.quantity
        if s.uff is not None:
            d["uff"] = list(s.uff)
        sensors.append(d)
    out = {"stack": head, "body": bodies}
    if stack.nodes:
        out["node"] = [{"name": n.name, "at": list(n.position)} for n in stack.nodes]
    for k, v in (("spring", springs), ("excitation", excitations), ("sensor", sensors)):
        if v:
            out[k] = v
    if stack.actuators:
        out["actuator"] = []
        for a in stack.actuators:
            d = {"name": a.name, "between": [a.body_a, a.body_b], "at": list(a.point), "direction": list(a.direction)}
            if a.force_limit != float("inf"):
                d["force_limit"] = a.force_limit
            out["actuator"].append(d)
    if stack.control_sensors:
        out["control_sensor"] = []
        for c in stack.control_sensors:
            d = {"name": c.name, "body": c.body, "at": list(c.point), "direction": list(c.direction),
                 "quantity": c.quantity}
            if c.reference is not None:
                d["relative_to"] = c.reference
            if c.noise.level:
                d["noise"] = {"level": c.noise.level, "corner": c.noise.corner, "slope": c.noise.slope}
            out["control_sensor"].append(d)
    if stack.measurement:
        from ..model.extensions import effect_to_dict
        out["measurement"] = [effect_to_dict(e) for e in stack.measurement]
    return out


def dumps(stack: Stack) -> str:
    """The stack file text."""
    import tomli_w

    return tomli_w.dumps(stack_to_dict(stack))


def write_stack(stack: Stack, path) -> None:
    """Write ``stack`` as a stack file (all numbers SI); never leaves a partial file."""
    text = dumps(stack)
    with atomic_write(path, encoding="utf-8") as fh:
        fh.write(text)
