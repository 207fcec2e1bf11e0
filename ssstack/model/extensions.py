"""The catalogue of causes: model extensions with physical parameters.

Each cause of a model-vs-measurement difference that the seeds name is a real extension,
either of the stack's physics (a changed copy of the :class:`~ssstack.model.stack.Stack`) or of the
measurement (how a measured TF differs from the stack's TF):

========================  ===========  ==========================================================
cause                     kind         what it is
========================  ===========  ==========================================================
``internal_resonance``    physics      an internal mode of a body: a modal mass on a spring
                                       (frequency, damping ratio, modal mass, direction, point),
                                       taken out of the body's rigid mass
``stiffness_scale``       physics      elastomers' complex stiffness off by a factor
``damping_scale``         physics      elastomers' dissipative part off by a factor
``spring_nonuniformity``  physics      one pad stiffer or softer by a factor
``cm_offset``             physics      a body's centre of mass elsewhere
``sensor_offset``         physics      a sensor not where modelled
``noise_floor``           measurement  acoustic pickup or sensor noise: ``|H| -> max(|H|, level)``
``support_resonance``     measurement  a resonance between the drive and the stack:
                                       ``H -> H T_s(f)``, ``T_s`` a single-DOF transmissibility
``base_rocking``          measurement  the driven base also rotates: ``H(s/x_g) + factor H(s/ry_g)``
``drive_cross_coupling``  measurement  excitation off its axis: ``H(s/z_g) + factor H(s/x_g)``
========================  ===========  ==========================================================

Physics extensions become bodies, springs and parameters of the stack (written as such in a
stack file); measurement extensions are kept in ``Stack.measurement`` and written as
``[[measurement]]`` tables. :func:`ssstack.diagnosis.predict.predict` gives what a measurement of a stack shows.

The two kinds are the protocols :class:`PhysicsEffect` (``cause``, ``parameters()``,
``apply(stack)``) and :class:`MeasurementEffect` (``cause``, ``measurement``, ``parameters()``,
``measure(name, f, H, columns)``); :data:`Effect` is either. Every effect is a frozen dataclass:
hashable, so a diagnosis can key its records by the effect itself.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Protocol, Union, runtime_checkable

import numpy as np

from elastomers.models import DampingScaled

from .errors import SsstackError
from .stack import Axis, Body, Spring, Stack



@runtime_checkable
class PhysicsEffect(Protocol):
    """A cause that changes the stack's physics: :meth:`apply` returns a changed copy of the
    stack (bodies, springs, parameters), written to a stack file as such."""

    cause: str

    def parameters(self) -> dict:
        """The physical parameters (SI numbers), as reported in a finding."""

    def apply(self, stack: Stack) -> Stack:
        """The stack with the effect applied."""


@runtime_checkable
class MeasurementEffect(Protocol):
    """A cause that changes what a measurement shows, not the stack: :meth:`measure` maps the
    stack's TF ``H`` of the TF ``name`` at frequencies ``f`` to the measured one; ``columns`` holds
    the direct-solve responses ``(sensor, excitation) -> (nf,)`` it may mix in (and
    ``"_ground"``, the names of the ground excitations). Kept in ``Stack.measurement``."""

    cause: str
    measurement: bool

    def parameters(self) -> dict:
        """The physical parameters (SI numbers), as reported in a finding."""

    def measure(self, name: str, f: np.ndarray, H: np.ndarray, columns: dict) -> np.ndarray:
        """The measured TF ``name`` given the stack's ``H``."""


Effect = Union[PhysicsEffect, MeasurementEffect]
"""Any entry of the catalogue."""

AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}
GROUND_ROT = {"x_g": "ry_g", "y_g": "rx_g", "z_g": "ry_g"}


def _direction(d):
    if isinstance(d, str):
        if d not in AXES:
            raise SsstackError(f"direction must be x, y or z, got {d!r}")
        return np.array(AXES[d])
    v = np.asarray(d, float)
    n = np.linalg.norm(v)
    if v.shape != (3,) or not n > 0:
        raise SsstackError(f"direction must be x, y, z or a non-zero 3-vector, got {d!r}")
    return v / n


# -- physics -------------------------------------------------------------------------------

@dataclass(frozen=True)
class InternalResonance:
    """An internal mode of ``body``: modal mass ``modal_mass_kg`` moving along ``direction`` at
    ``point`` on a spring tuned to ``frequency_hz`` with ``damping_ratio`` (as a loss factor
    ``2 zeta``). The modal mass is taken out of the body's rigid mass at ``point``, so the
    stack is unchanged at low frequency. A flexible body stays flexible (the mode is one its finite
    elements do not have, e.g. of a joint): the modal mass hangs at ``point`` of the elastic body and is
    taken out of it uniformly (total mass kept; the CM moves by ``m_i (point - cm) / m``).

    Realized with bodies and springs only: a small body at ``point`` (inertia 1e-3 of
    ``m a^2``, ``a`` = 1 cm) held by four springs at ``point +- a e1, +- a e2`` (e1, e2 normal
    to ``direction``), each ``k/4`` along ``direction`` and ``1000 k/4`` across it: its other
    five modes lie 22-1000 times higher (out of a measured band for modes above 50 Hz).
    """

    body: str
    frequency_hz: float
    damping_ratio: float = 0.01
    modal_mass_kg: float = 0.1
    direction: str = "z"
    point: tuple | None = None
    cause = "internal_resonance"

    def parameters(self) -> dict:
        d = self.direction if isinstance(self.direction, str) else [float(x) for x in self.direction]
        return {"body": self.body, "frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "modal_mass_kg": self.modal_mass_kg, "direction": d, "at_m": self.at_m}

    @property
    def at_m(self):
        """The point of the body the mode hangs at (stack coordinates), ``None``: its CM."""
        return None if self.point is None else [float(x) for x in self.point]

    def names(self):
        d = self.direction if isinstance(self.direction, str) else "d"
        tag = f"{self.body}~mode{self.frequency_hz:.6g}{d}"
        return tag, [f"{tag}~k{i}" for i in range(1, 5)]

    def apply(self, stack: Stack) -> Stack:
        b = stack.body(self.body)
        mi = float(self.modal_mass_kg)
        f, z = float(self.frequency_hz), float(self.damping_ratio)
        if not (np.isfinite(f) and f > 0 and np.isfinite(z) and z >= 0 and np.isfinite(mi) and mi > 0):
            raise SsstackError(f"internal_resonance of '{self.body}': need frequency > 0, damping >= 0, modal mass > 0")
        if mi >= 0.5 * b.mass:
            raise SsstackError(f"internal_resonance of '{self.body}': modal mass {mi:g} kg must be below half the "
                               f"body's {b.mass:g} kg")
        d = _direction(self.direction)
        p = np.asarray(b.cm if self.point is None else self.point, float)
        m2 = b.mass - mi
        parent = _flexible_parent(b, m2) if b.flexible is not None else self._rigid_parent(b, m2, p)
        a = 0.01
        tag, spring_names = self.names()
        sub = Body(tag, mi, tuple(p), tuple(map(tuple, 1e-3 * mi * a * a * np.eye(3))))
        e1 = np.cross(d, [1.0, 0, 0] if abs(d[0]) < 0.9 else [0, 1.0, 0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(d, e1)
        k = mi * (2 * np.pi * f) ** 2
        frame = (tuple(e1), tuple(e2), tuple(d))
        ax = (Axis(_const(1e3 * k / 4)), Axis(_const(1e3 * k / 4)), Axis(_const(k / 4), 0.0, 2 * z))
        springs = [Spring(n, b.name, tag, tuple(p + a * s), tuple(p + a * s), ax, frame)
                   for n, s in zip(spring_names, (e1, -e1, e2, -e2))]
        bodies = tuple(parent if x.name == b.name else x for x in stack.bodies) + (sub,)
        return replace(stack, bodies=bodies, springs=stack.springs + tuple(springs))

    def _rigid_parent(self, b: Body, m2: float, p: np.ndarray) -> Body:
        """The rigid body less the modal mass at ``p``: mass, CM and inertia such that it and the modal mass
        together have the body's."""
        mi, c = b.mass - m2, np.asarray(b.cm)
        c2 = (b.mass * c - mi * p) / m2
        J = np.asarray(b.inertia)
        r = c - c2
        J = J + b.mass * (r @ r * np.eye(3) - np.outer(r, r))           # about c2
        q = p - c2
        J2 = J - mi * (q @ q * np.eye(3) - np.outer(q, q))
        if np.linalg.eigvalsh(J2).min() <= 0:
            raise SsstackError(f"internal_resonance of '{self.body}': the modal mass at {p.tolist()} leaves the body "
                               "without a positive inertia")
        return Body(b.name, m2, tuple(c2), tuple(map(tuple, J2)), b.outline)


def _flexible_parent(b: Body, m2: float) -> Body:
    """A flexible body less a modal mass: still flexible (its finite elements have one density, so the mass
    comes out uniformly: CM kept, inertia and mass matrix times ``m2 / m``, elastic frequencies times
    ``sqrt(m / m2)``); the total mass is kept exactly, the total CM moves by ``m_i (p - cm) / m``."""
    try:
        return Body.from_shape(b.name, b.outline, mass=m2, flexible=b.flexible)
    except SsstackError as exc:
        raise SsstackError(f"internal_resonance of '{b.name}' (flexible): {exc}") from None


def _const(k):
    from elastomers.models import Constant
    return Constant(float(k))


def _select_springs(stack, springs):
    names = [s.name for s in stack.springs]
    if not springs:
        return set(names)
    for n in springs:
        if n not in names:
            raise SsstackError(f"no spring '{n}' in stack '{stack.name}'")
    return set(springs)


def _scale_axes(stack, chosen, axes, fn):
    out = []
    for s in stack.springs:
        if s.name in chosen:
            new = tuple(fn(a) if "xyz"[j] in axes else a for j, a in enumerate(s.axes))
            s = replace(s, axes=new)
        out.append(s)
    return replace(stack, springs=tuple(out))


def _is_internal(spring_name: str) -> bool:
    return "~mode" in spring_name


@dataclass(frozen=True)
class StiffnessScale:
    """The springs' complex stiffness (elastic and dissipative alike) times ``factor``, on
    ``axes`` of ``springs`` (default: every spring but internal-mode ones)."""

    factor: float
    springs: tuple = ()
    axes: str = "xyz"
    cause = "stiffness_scale"

    def parameters(self) -> dict:
        return {"factor": self.factor, "axes": self.axes, "springs": list(self.springs) or "all"}

    def apply(self, stack: Stack) -> Stack:
        f = float(self.factor)
        if not (np.isfinite(f) and f > 0):
            raise SsstackError(f"stiffness_scale: factor must be positive, got {self.factor!r}")
        chosen = {n for n in _select_springs(stack, self.springs) if not _is_internal(n)}
        return _scale_axes(stack, chosen, self.axes,
                           lambda a: Axis(a.stiffness.scaled(f), a.damping * f, a.loss_factor))


@dataclass(frozen=True)
class DampingScale:
    """The springs' dissipation times ``factor``: the imaginary part of every model, viscous
    dampers and loss factors (default: every spring but internal-mode ones)."""

    factor: float
    springs: tuple = ()
    axes: str = "xyz"
    cause = "damping_scale"

    def parameters(self) -> dict:
        return {"factor": self.factor, "axes": self.axes, "springs": list(self.springs) or "all"}

    def apply(self, stack: Stack) -> Stack:
        f = float(self.factor)
        if not (np.isfinite(f) and f > 0):
            raise SsstackError(f"damping_scale: factor must be positive, got {self.factor!r}")
        chosen = {n for n in _select_springs(stack, self.springs) if not _is_internal(n)}

        def fn(a):
            m = a.stiffness
            if isinstance(m, DampingScaled):
                m = DampingScaled(m.base, m.factor * f)
            elif not (m.is_constant and complex(m.dc()).imag == 0):
                m = DampingScaled(m, f)
            return Axis(m, a.damping * f, a.loss_factor * f)
        return _scale_axes(stack, chosen, self.axes, fn)


@dataclass(frozen=True)
class SpringNonuniformity:
    """One spring (pad) stiffer or softer: its axes' complex stiffness times ``factor``."""

    spring: str
    factor: float
    cause = "spring_nonuniformity"

    def parameters(self) -> dict:
        return {"spring": self.spring, "factor": self.factor}

    def apply(self, stack: Stack) -> Stack:
        return StiffnessScale(self.factor, (self.spring,)).apply(stack)


@dataclass(frozen=True)
class CmOffset:
    """``body``'s centre of mass moved by ``offset_m`` (inertia about the CM unchanged;
    springs, sensors and loads stay at their points)."""

    body: str
    offset_m: tuple
    cause = "cm_offset"

    def parameters(self) -> dict:
        return {"body": self.body, "offset_m": [float(x) for x in self.offset_m]}

    def apply(self, stack: Stack) -> Stack:
        b = stack.body(self.body)
        off = np.asarray(self.offset_m, float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise SsstackError(f"cm_offset of '{self.body}': offset_m must be 3 finite numbers")
        if b.flexible is not None:
            raise SsstackError(f"cm_offset of '{self.body}': a flexible body's CM is that of its shape (its finite "
                               "elements have one density); move or change the shape instead")
        return stack.with_body(self.body, cm=tuple(np.asarray(b.cm) + off))


@dataclass(frozen=True)
class SensorOffset:
    """A point sensor ``sensor`` that sits ``offset_m`` away from where it is modelled; or, with
    ``body`` instead of ``sensor``, every point sensor on that body moved together (a
    mis-mounted sensor block)."""

    sensor: str = ""
    offset_m: tuple = (0.0, 0.0, 0.0)
    body: str = ""
    cause = "sensor_offset"

    def parameters(self) -> dict:
        key = {"sensor": self.sensor} if self.sensor else {"body": self.body}
        return {**key, "offset_m": [float(x) for x in self.offset_m]}

    def _moves(self, s) -> bool:
        if self.sensor:
            return s.name == self.sensor
        return s.body == self.body and s.kind == "point"

    def apply(self, stack: Stack) -> Stack:
        off = np.asarray(self.offset_m, float)
        if off.shape != (3,) or not np.all(np.isfinite(off)):
            raise SsstackError(f"sensor_offset of '{self.sensor or self.body}': offset_m must be 3 finite numbers")
        if bool(self.sensor) == bool(self.body):
            raise SsstackError("sensor_offset: give either a sensor or a body (all its point sensors)")
        out = []
        found = False
        for s in stack.sensors:
            if self._moves(s):
                if s.kind != "point":
                    raise SsstackError(f"sensor_offset: sensor '{s.name}' measures a rotation (no point to move)")
                s = replace(s, point=tuple(np.asarray(s.point) + off))
                found = True
            out.append(s)
        if not found:
            what = f"sensor '{self.sensor}'" if self.sensor else f"point sensor on body '{self.body}'"
            raise SsstackError(f"no {what} in stack '{stack.name}'")
        return replace(stack, sensors=tuple(out))


# -- measurement ----------------------------------------------------------------------------

@dataclass(frozen=True)
class NoiseFloor:
    """Acoustic pickup or sensor noise: a level (the TF's units) the measurement cannot go
    below, ``|H| -> max(|H|, L(f))``, on ``tfs`` (default all). ``L`` is the plateau ``level``;
    with ``onset_hz > 0`` it rises in below the onset, ``L(f) = level / sqrt(1 + (onset_hz /
    f)^(2 slope))`` (room pickup that grows in over an octave or two: ``(f / onset)^slope``
    below the onset).

    Why ``max``: pickup of magnitude ``L`` and random phase adds to the response, and by
    Jensen's formula ``E[ln |H + L e^{i phi}|] = ln max(|H|, L)`` exactly: the mean of the
    measured log-magnitude (what a comparison in dB sees) is the larger of the two."""

    level: float
    tfs: tuple = ()
    onset_hz: float = 0.0
    slope: float = 2.0
    cause = "noise_floor"
    measurement = True

    def parameters(self) -> dict:
        return {"level": self.level, "onset_hz": self.onset_hz, "slope": self.slope, "tfs": list(self.tfs) or "all"}

    def level_at(self, f) -> np.ndarray:
        """The floor ``L(f)`` at frequencies ``f``."""
        f = np.asarray(f, float)
        if not self.onset_hz > 0:
            return np.full(f.shape, float(self.level))
        with np.errstate(divide="ignore", over="ignore"):
            x = (self.onset_hz / np.maximum(f, 1e-300)) ** (2 * self.slope)
        return self.level / np.sqrt(1 + x)

    def measure(self, name, f, H, columns):
        if self.tfs and name not in self.tfs:
            return H
        mag = np.abs(H)
        floor = np.maximum(mag, self.level_at(f) if self.onset_hz > 0 else self.level)
        ph = np.where(mag > 0, H / np.where(mag > 0, mag, 1), 1.0)
        return floor * ph


@dataclass(frozen=True)
class Calibration:
    """A gain error of the measurement chain: the TFs of ``sensor`` (a sensor's calibration),
    or of ``excitation`` (its reference channel's), or every TF (neither given) come out
    ``factor`` times the stack's, ``H -> factor H`` (a wrong unit label is a factor too:
    data in m/m labelled mm/m read as 1e-3 of the truth)."""

    factor: float
    sensor: str = ""
    excitation: str = ""
    cause = "calibration"
    measurement = True

    def __post_init__(self):
        if self.sensor == "all":             # as reported for every TF
            object.__setattr__(self, "sensor", "")
        if not (np.isfinite(self.factor) and self.factor > 0):
            raise SsstackError(f"calibration: factor must be positive and finite, got {self.factor!r}")
        if self.sensor and self.excitation:
            raise SsstackError("calibration: give a sensor or an excitation (or neither: every TF), not both")

    def parameters(self) -> dict:
        if self.excitation:
            return {"factor": self.factor, "excitation": self.excitation}
        return {"factor": self.factor, "sensor": self.sensor or "all"}

    def measure(self, name, f, H, columns):
        s, exc = name.split("/")
        if (self.sensor and s != self.sensor) or (self.excitation and exc != self.excitation):
            return H
        return self.factor * H


@dataclass(frozen=True)
class SupportResonance:
    """A resonance of the structure between the drive (where the reference is measured) and
    the stack: ``H -> H T_s``, ``T_s = (1 + 2 i z r) / (1 - r^2 + 2 i z r)``, ``r = f / frequency_hz``,
    for TFs of ``excitation`` (default every ground excitation)."""

    frequency_hz: float
    damping_ratio: float = 0.05
    excitation: str = ""
    cause = "support_resonance"
    measurement = True

    def parameters(self) -> dict:
        return {"frequency_hz": self.frequency_hz, "damping_ratio": self.damping_ratio,
                "excitation": self.excitation or "ground"}

    def measure(self, name, f, H, columns):
        exc = name.split("/")[1]
        if self.excitation and exc != self.excitation:
            return H
        if not self.excitation and exc not in columns["_ground"]:
            return H
        r = np.asarray(f) / self.frequency_hz
        z = self.damping_ratio
        return H * (1 + 2j * z * r) / (1 - r * r + 2j * z * r)


@dataclass(frozen=True)
class BaseRocking:
    """The driven base also rotates: per unit drive ``excitation`` (a translational ground
    excitation) the base turns ``factor`` rad/m about ``axis`` (ground DOF, default ry_g
    for x_g and z_g, rx_g for y_g)."""

    excitation: str
    factor: float
    axis: str = ""
    cause = "base_rocking"
    measurement = True

    def parameters(self) -> dict:
        return {"excitation": self.excitation, "factor": self.factor, "axis": self.rot_axis()}

    def rot_axis(self):
        return self.axis or GROUND_ROT.get(self.excitation, "ry_g")

    def measure(self, name, f, H, columns):
        s, exc = name.split("/")
        if exc != self.excitation:
            return H
        return H + self.factor * columns[(s, self.rot_axis())]


@dataclass(frozen=True)
class DriveCrossCoupling:
    """The drive ``excitation`` has a component ``factor`` along ``into`` (another ground
    DOF, e.g. a vertical drive with a horizontal part): ``H(s/e) + factor H(s/into)``."""

    excitation: str
    into: str
    factor: float
    cause = "drive_cross_coupling"
    measurement = True

    def parameters(self) -> dict:
        return {"excitation": self.excitation, "into": self.into, "factor": self.factor}

    def measure(self, name, f, H, columns):
        s, exc = name.split("/")
        if exc != self.excitation:
            return H
        return H + self.factor * columns[(s, self.into)]


CAUSES = {c.cause: c for c in (InternalResonance, StiffnessScale, DampingScale, SpringNonuniformity, CmOffset,
                               SensorOffset, Calibration, NoiseFloor, SupportResonance, BaseRocking,
                               DriveCrossCoupling)}


def is_measurement(effect: Effect) -> bool:
    """Whether ``effect`` is a :class:`MeasurementEffect` (changes the measurement, not the stack)."""
    return bool(getattr(effect, "measurement", False))


def extend(stack: Stack, effect: Effect) -> Stack:
    """``stack`` with ``effect`` applied: physics changed, or the measurement effect recorded."""
    if is_measurement(effect):
        return replace(stack, measurement=tuple(stack.measurement) + (effect,))
    out = effect.apply(stack)
    note = f"extended: {effect.cause} {effect.parameters()}"
    return replace(out, notes=tuple(out.notes) + (note,))


def effect_from_dict(d: dict) -> Effect:
    """An effect from a ``[[measurement]]`` or ``[[extension]]`` table (SI numbers)."""
    d = dict(d)
    cause = d.pop("cause", None)
    if cause not in CAUSES:
        raise SsstackError(f"unknown cause {cause!r}; expected one of {', '.join(CAUSES)}")
    cls = CAUSES[cause]
    if "at_m" in d:                  # the JSON name of an internal mode's point
        if "point" in d:
            raise SsstackError(f"{cause}: give the point as at_m or point, not both")
        d["point"] = d.pop("at_m")
    if isinstance(d.get("direction"), list):
        d["direction"] = tuple(d["direction"])
    for k in ("tfs", "springs", "offset_m", "point"):
        if k in d and isinstance(d[k], list):
            d[k] = tuple(d[k])
    try:
        return cls(**d)
    except TypeError as exc:
        raise SsstackError(f"{cause}: {exc}") from None


def effect_to_dict(e: Effect) -> dict:
    out = {"cause": e.cause}
    for k in e.__dataclass_fields__:
        v = getattr(e, k)
        if isinstance(v, tuple):
            if not v:
                continue
            v = list(v)
        if v is None or v == "":
            continue
        out[k] = v
    return out
