"""Synthetic "measured" data from a truth stack, for tests and the bundled example data.

Deliberately independent of :mod:`ssstack.model.extensions` (what the diagnosis fits): every effect
is built here from the model objects in its own way, applied to the physics where it is
physical, so a test that hides an effect and asks the diagnosis to find it does not grade
the diagnosis against its own assumptions:

* an internal mode is a separate rattling body on **three** springs in a triangle (the
  diagnosis uses four in a cross), with its mass taken from the parent body here;
* a support resonance is a heavy support **body** (500 times the stack's mass) on springs
  between the ground and the stack, loaded by the stack (the diagnosis multiplies by a
  single-DOF transmissibility);
* acoustic pickup is an incoherent signal of random phase added to each point (the
  diagnosis adds powers);
* scaled or differently damped elastomers are new stiffness models built here (tables of
  the scaled complex stiffness);
* cross-coupling and rocking come from solving the truth for the other ground DOF and
  superposing, as a tilted drive would.

Data carry complex relative noise ``(n1 + i n2) * noise / sqrt(2)`` with normal n1, n2.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from elastomers.models import Constant, FrequencyTable

from ..io.measured import MeasuredData, MeasuredTF
from ..model.errors import SsstackError
from ..model.stack import Axis, Body, GroundMotion, Spring, Stack
from ..frequency.solve import frequency_response

_DIRS = {"x": np.array([1.0, 0, 0]), "y": np.array([0, 1.0, 0]), "z": np.array([0, 0, 1.0])}


def _table(model, f, re_scale=1.0, im_scale=1.0):
    """A dense table of ``re_scale Re k + i im_scale Im k`` (log-spaced 0.01 Hz - 20 kHz, and 0)."""
    fr = np.concatenate([[0.0], np.geomspace(0.01, 2e4, 400)])
    k = np.asarray(model.at(fr), complex)
    return FrequencyTable(tuple(fr), tuple(re_scale * k.real), tuple(im_scale * k.imag))


def rattler(stack: Stack, body: str, frequency_hz: float, damping_ratio: float, mass: float,
            direction: str = "z", point=None) -> Stack:
    """Truth of an internal mode: a rattling body of ``mass`` on three springs (triangle of
    side 3 cm), tuned to ``frequency_hz`` along ``direction`` (1000 times stiffer across, small
    inertia: its other modes are 22 times higher or more), its mass taken out of ``body`` (of a
    flexible body uniformly, as :class:`ssstack.model.extensions.InternalResonance` does)."""
    b = stack.body(body)
    d = _DIRS[direction]
    p = np.asarray(b.cm if point is None else point, float)
    c = np.asarray(b.cm, float)
    M = b.mass
    m2 = M - mass
    cn = (M * c - mass * p) / m2
    J = np.asarray(b.inertia, float)
    r = c - cn
    J = J + M * (np.dot(r, r) * np.eye(3) - np.outer(r, r))
    q = p - cn
    J = J - mass * (np.dot(q, q) * np.eye(3) - np.outer(q, q))
    parent = Body(b.name, m2, tuple(cn), tuple(map(tuple, J)), b.outline)
    if b.flexible is not None:      # stays flexible: one density, so the mass comes out uniformly
        parent = Body.from_shape(b.name, b.outline, mass=m2, flexible=b.flexible)
    name = f"{body}_rattler{frequency_hz:g}{direction}"
    R = 0.03 / np.sqrt(3)
    sub = Body(name, mass, tuple(p), tuple(map(tuple, 1e-3 * mass * R * R * np.eye(3))))
    u = np.cross(d, [0, 1.0, 0] if abs(d[1]) < 0.9 else [1.0, 0, 0])
    u /= np.linalg.norm(u)
    v = np.cross(d, u)
    k = mass * (2 * np.pi * frequency_hz) ** 2 * (1 + 2j * damping_ratio)
    frame = (tuple(u), tuple(v), tuple(d))
    springs = []
    for i, ang in enumerate((0.0, 2 * np.pi / 3, 4 * np.pi / 3)):
        at = tuple(p + R * (np.cos(ang) * u + np.sin(ang) * v))
        ax = (Axis(Constant(1e3 * k.real / 3)), Axis(Constant(1e3 * k.real / 3)), Axis(Constant(k / 3)))
        springs.append(Spring(f"{name}_s{i}", body, name, at, at, ax, frame))
    bodies = tuple(parent if x.name == body else x for x in stack.bodies) + (sub,)
    return replace(stack, bodies=bodies, springs=stack.springs + tuple(springs))


def support(stack: Stack, frequency_hz: float, damping_ratio: float, mass_ratio: float = 500.0) -> Stack:
    """Truth of a support resonance: a support block of ``mass_ratio`` times the stack's mass,
    on four springs to the ground tuned (unloaded) to ``frequency_hz`` in x, y and z (far
    apart, at the block's CM height, so that it translates without rocking); the stack's
    ground springs attach to it instead of the ground."""
    m_stack = sum(b.mass for b in stack.bodies)
    Ms = mass_ratio * m_stack
    ground = [s for s in stack.springs if "ground" in (s.body_a, s.body_b)]
    pts = np.array([s.point_a if s.body_a == "ground" else s.point_b for s in ground])
    cm = (float(pts[:, 0].mean()), float(pts[:, 1].mean()), float(pts[:, 2].min()))
    side = 3.0           # springs far apart, at the CM's height: translation does not rock the support
    I = Ms * (0.3 ** 2 + 0.1 ** 2) / 12
    sup = Body("support", Ms, cm, ((I, 0, 0), (0, I, 0), (0, 0, 2 * I)))
    w = 2 * np.pi * frequency_hz
    k = Ms * w * w / 4
    c = 2 * damping_ratio * w * Ms / 4           # viscous dampers: a damping ratio at the resonance
    springs = []
    for i, (x, y) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
        at = (cm[0] + x * side / 2, cm[1] + y * side / 2, cm[2])
        springs.append(Spring(f"support_s{i}", "ground", "support", at, at, (Axis(Constant(k), c),) * 3))
    moved = []
    for s in stack.springs:
        if s.body_a == "ground":
            s = replace(s, body_a="support")
        elif s.body_b == "ground":
            s = replace(s, body_b="support")
        moved.append(s)
    return replace(stack, bodies=stack.bodies + (sup,), springs=tuple(springs) + tuple(moved))


def scaled_elastomers(stack: Stack, re_scale: float = 1.0, im_scale: float = 1.0, axes: str = "xyz",
                      springs=None) -> Stack:
    """Truth of stiffer/softer or more/less damped elastomers: every chosen axis's stiffness
    replaced by a table of ``re_scale Re k + i im_scale Im k`` (viscous c and loss factor
    scaled alike: by ``re_scale`` for stiffness, ``im_scale`` for dissipation)."""
    out = []
    for s in stack.springs:
        if springs is not None and s.name not in springs:
            out.append(s)
            continue
        axs = []
        for j, a in enumerate(s.axes):
            if "xyz"[j] not in axes or (a.stiffness.is_constant and a.stiffness.dc() == 0):
                axs.append(a)
                continue
            m = a.stiffness
            # dissipation of the loss factor and damper go into the table as well
            K = _table(m, None)
            fr = np.asarray(K.freq_hz)
            k = np.asarray(K.at(fr)) * (1 + 1j * a.loss_factor) + 1j * 2 * np.pi * fr * a.damping
            axs.append(Axis(FrequencyTable(tuple(fr), tuple(re_scale * k.real),
                                           tuple(im_scale * re_scale * k.imag))))
        out.append(replace(s, axes=tuple(axs)))
    return replace(stack, springs=tuple(out))


def moved_cm(stack: Stack, body: str, offset) -> Stack:
    b = stack.body(body)
    if b.flexible is not None:
        raise SsstackError(f"moved_cm of '{body}': a flexible body's CM is that of its shape")
    nb = Body(b.name, b.mass, tuple(np.asarray(b.cm) + np.asarray(offset, float)), b.inertia, b.outline)
    return replace(stack, bodies=tuple(nb if x.name == body else x for x in stack.bodies))


def moved_sensor(stack: Stack, sensor: str, offset) -> Stack:
    return replace(stack, sensors=tuple(replace(s, point=tuple(np.asarray(s.point) + np.asarray(offset, float)))
                                        if s.name == sensor else s for s in stack.sensors))


def measure(truth: Stack, tfs, f_hz, *, noise: float = 0.02, rng=None, acoustic=None, cross=None,
            coherence: bool = True, gain=None) -> MeasuredData:
    """Synthetic measurement of ``tfs`` (``sensor/excitation``) on ``truth``.

    Parameters
    ----------
    acoustic : (level, tfs) or (level, tfs, onset_hz, slope) or None
        Incoherent pickup of magnitude ``level`` and random phase on those TFs (all if None);
        with an onset, the pickup grows in below it as ``(f / onset_hz)^slope`` (a hard knee:
        ``level min(1, (f / onset_hz)^slope)``).
    cross : list of (excitation, other ground DOF, factor)
        The drive of ``excitation`` also moves ``other`` by ``factor`` per unit (a tilted or
        rocking drive): solved for and superposed.
    gain : dict or None
        A sensor's (or an excitation's reference channel's) name -> the gain its signal is
        read with (a calibration error): the sensor's TFs times it (an excitation's divided by it).
    """
    rng = np.random.default_rng(rng)
    f = np.asarray(f_hz, float)
    extra = []
    for e, other, _ in cross or ():
        if other not in {x.name for x in truth.excitations}:
            extra.append(GroundMotion(other, other[:-2]))
    st = replace(truth, excitations=tuple(truth.excitations) + tuple(extra), tfs=())
    frf = frequency_response(st, f)
    out = []
    for name in tfs:
        s, e = name.split("/")
        H = frf.values[:, frf.outputs.index(s), frf.inputs.index(e)].copy()
        for e2, other, fac in cross or ():
            if e2 == e:
                H = H + fac * frf.values[:, frf.outputs.index(s), frf.inputs.index(other)]
        if acoustic is not None and (acoustic[1] is None or name in acoustic[1]):
            L = acoustic[0] * (np.minimum(1.0, (f / acoustic[2]) ** acoustic[3]) if len(acoustic) > 2 else 1.0)
            H = H + L * np.exp(2j * np.pi * rng.random(len(f)))
        if gain:
            H = H * gain.get(s, 1.0) / gain.get(e, 1.0)
        n = (rng.normal(size=len(f)) + 1j * rng.normal(size=len(f))) * noise / np.sqrt(2)
        H = H * (1 + n)
        coh = np.clip(1 - 2 * noise ** 2 * np.ones(len(f)), 0, 1) if coherence else None
        out.append(MeasuredTF(name, s, e, f.copy(), H, coh))
    return MeasuredData(tuple(out), f"synthetic: {truth.name}")
