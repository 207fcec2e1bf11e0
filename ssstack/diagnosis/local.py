r"""The change a physics effect makes to the current model's matrices, on the DOFs it touches.

An effect changes a few bodies (a CM moved, a modal mass taken out), springs (one pad scaled, an
internal mode's springs added) or sensors (one moved). Assembly is a sum over bodies and springs,
so the change of ``Z``, ``R`` and ``S`` is that of a *sub-stack* holding only what changed (and
the bodies its springs join): :func:`local_change` assembles that sub-stack before and after
(:func:`ssstack.frequency.assembly.assemble`, the one assembly) instead of the whole stack. The
DOFs ``P`` it touches and those it adds (``N``, an internal mode's body) are what a low-rank
update of the current factorization needs (:func:`ssstack.diagnosis.sensitivity.low_rank_responses`).
:func:`full_change` gets the same from the whole changed assembly, for changes a sub-stack cannot
express (nodes, flexible bodies, changed excitations).
"""

from __future__ import annotations

from dataclasses import replace
from typing import NamedTuple

import numpy as np

from ..frequency.assembly import assemble
from ..model.stack import GROUND, GroundMotion, PointLoad, Stack
from .problem import GROUND6


class Change(NamedTuple):
    """The change of the matrices on the current DOFs ``P``: ``dZ (nf, p, p)``, ``dR (nf, p,
    n_exc)``; the sensor matrix ``S`` on the current DOFs (the current one itself if unchanged);
    and for added DOFs ``N`` (``None`` without): ``Z`` between them and ``P`` (``ZPN``, ``ZNP``),
    among them (``ZNN``), their ``R`` rows ``RN`` and sensor columns ``SN``."""

    P: np.ndarray
    dZ: np.ndarray
    dR: np.ndarray
    S: np.ndarray
    ZPN: np.ndarray | None = None
    ZNP: np.ndarray | None = None
    ZNN: np.ndarray | None = None
    RN: np.ndarray | None = None
    SN: np.ndarray | None = None


class Current(NamedTuple):
    """What a change is taken against: the current model, its assembly (with every ground DOF as
    an excitation, :func:`with_ground`), its ``R`` at the frequencies ``f``, and each DOF's index."""

    stack: Stack
    asm: object
    R: np.ndarray
    f: np.ndarray
    index: dict
    subs: dict               # (the parts of a sub-stack) -> its assembly, Z and R (the current side, kept)


def with_ground(stack: Stack) -> Stack:
    """``stack`` with every ground DOF as an excitation (as :func:`ssstack.diagnosis.predict.responses`)."""
    have = {e.dof + "_g" for e in stack.excitations if isinstance(e, GroundMotion)}
    names = {e.name for e in stack.excitations}
    extra = [GroundMotion(d, d[:-2]) for d in GROUND6 if d not in have and d not in names]
    return replace(stack, excitations=tuple(stack.excitations) + tuple(extra), tfs=())


def block_z(asm, f, P) -> np.ndarray:
    """``Z(f)`` of an assembly on the DOFs ``P`` only, ``(nf, |P|, |P|)``: the frequency
    coefficients of ``K0, C, M, K_m`` times the matrices, one product for every frequency."""
    P = np.asarray(P, int)
    ix = np.ix_(P, P)
    w = 2 * np.pi * np.asarray(f, float)
    coeffs = np.column_stack([np.ones(len(w), complex), 1j * w, -(w * w)]
                             + [np.asarray(model.at(f), complex) for model in asm.models])
    mats = np.array([asm.K0[ix], asm.C[ix], asm.M[ix]] + [Km[ix] for Km in asm.Km], complex)
    return (coeffs @ mats.reshape(len(mats), -1)).reshape(len(w), len(P), len(P))


def full_change(cur: Current, asm1) -> Change:
    """The :class:`Change` from the whole changed assembly ``asm1`` (compared with the current
    one at the lowest and highest frequency). Raises ``ValueError`` if ``asm1`` lost DOFs,
    sensors or excitations of the current model."""
    asm, f = cur.asm, cur.f
    pos = {n: i for i, n in enumerate(asm1.dof_names)}
    if any(n not in pos for n in asm.dof_names) or asm1.sensor_names != asm.sensor_names \
            or asm1.exc_names != asm.exc_names:
        raise ValueError("the changed stack lost DOFs, sensors or excitations: no low-rank update")
    old = np.array([pos[n] for n in asm.dof_names], int)
    N = np.setdiff1d(np.arange(asm1.n), old)
    ends = f[[0, -1]]
    Z1 = asm1.dynamic_stiffness(ends)
    d = np.abs(Z1[:, old][:, :, old] - asm.dynamic_stiffness(ends)).max(axis=0)
    hit = np.any(d > 0, axis=0) | np.any(d > 0, axis=1)
    if len(N):
        hit |= np.any(np.abs(Z1[:, old][:, :, N]) > 0, axis=(0, 2)) | np.any(np.abs(Z1[:, N][:, :, old]) > 0, axis=(0, 1))
    R1 = asm1.excitation_force(f)
    hit |= np.any(np.abs(R1[:, old] - cur.R) > 0, axis=(0, 2))
    P = np.nonzero(hit)[0]
    S = asm.S if np.array_equal(asm1.S[:, old], asm.S) else asm1.S[:, old]
    B = block_z(asm1, f, np.concatenate([old[P], N]))
    p = len(P)
    dZ = B[:, :p, :p] - block_z(asm, f, P)
    dR = R1[:, old[P]] - cur.R[:, P]
    if not len(N):
        return Change(P, dZ, dR, S)
    return Change(P, dZ, dR, S, B[:, :p, p:], B[:, p:, :p], B[:, p:, p:], R1[:, N], asm1.S[:, N])


def _differing(a: dict, b: dict) -> set:
    """Names whose objects differ between ``a`` and ``b`` (present in one only, or not the same object)."""
    return {n for n in set(a) | set(b) if a.get(n) is not b.get(n)}


class _Parts(NamedTuple):
    bodies: set
    springs: set
    sensors: set


def _parts(cur: Stack, changed: Stack) -> _Parts | None:
    """The bodies, springs and sensors of the sub-stacks, or ``None`` when a sub-stack cannot
    express the change (nodes, flexible bodies, changed excitations or ground reference, a body
    or sensor removed)."""
    if cur.nodes or changed.nodes or any(b.flexible is not None for b in cur.bodies + changed.bodies):
        return None
    if (changed.ground_reference != cur.ground_reference or len(changed.excitations) != len(cur.excitations)
            or any(a is not b for a, b in zip(cur.excitations, changed.excitations))):
        return None
    cb, nb = {b.name: b for b in cur.bodies}, {b.name: b for b in changed.bodies}
    if any(n not in nb for n in cb) or [s.name for s in cur.sensors] != [s.name for s in changed.sensors]:
        return None
    bodies = _differing(cb, nb)
    cs, ns = {s.name: s for s in cur.springs}, {s.name: s for s in changed.springs}
    springs = _differing(cs, ns)
    springs |= {s.name for s in cur.springs + changed.springs if s.body_a in bodies or s.body_b in bodies}
    sensors = {b.name for a, b in zip(cur.sensors, changed.sensors) if a is not b or b.body in bodies}
    ends = {e for n in springs for s in (cs.get(n), ns.get(n)) if s is not None for e in (s.body_a, s.body_b)}
    sens_bodies = {s.body for s in changed.sensors if s.name in sensors}
    return _Parts((bodies | ends | sens_bodies) - {GROUND}, springs, sensors)


def _sub(stack: Stack, parts: _Parts) -> Stack:
    """The sub-stack of ``stack`` holding ``parts`` (and the ground excitations, the point loads on them)."""
    bodies = tuple(b for b in stack.bodies if b.name in parts.bodies)
    exc = tuple(e for e in stack.excitations if isinstance(e, GroundMotion)
                or (isinstance(e, PointLoad) and e.body in parts.bodies))
    return with_ground(Stack(stack.name, bodies, tuple(s for s in stack.springs if s.name in parts.springs), exc,
                             tuple(s for s in stack.sensors if s.name in parts.sensors),
                             ground_reference=stack.ground_reference))


def _on(asm, f, exc_index: dict, n_exc: int):
    """``Z`` on all the DOFs of a sub-assembly and its ``R`` with the current model's excitation columns."""
    R = np.zeros((len(f), asm.n, n_exc), complex)
    Rs = asm.excitation_force(f)
    for j, e in enumerate(asm.exc_names):
        R[:, :, exc_index[e]] = Rs[:, :, j]
    return block_z(asm, f, np.arange(asm.n)), R


def local_change(cur: Current, changed: Stack) -> Change | None:
    """The :class:`Change` from the current model to ``changed`` by assembling only the
    sub-stacks of what differs (bodies, springs and sensors that are not the same objects; the
    bodies their springs join), or ``None`` when that cannot express it (:func:`full_change` then)."""
    parts = _parts(cur.stack, changed)
    if parts is None:
        return None
    asm = cur.asm
    f, n_exc = cur.f, len(asm.exc_names)
    exc_index = {e: j for j, e in enumerate(asm.exc_names)}
    key = tuple(frozenset(x) for x in parts)
    if key not in cur.subs:
        if len(cur.subs) > 64:
            cur.subs.clear()
        a0 = assemble(_sub(cur.stack, parts))
        cur.subs[key] = (a0,) + _on(a0, f, exc_index, n_exc)
    a0, Z0, R0 = cur.subs[key]
    a1 = assemble(_sub(changed, parts))
    Z1, R1 = _on(a1, f, exc_index, n_exc)
    pos1 = {n: i for i, n in enumerate(a1.dof_names)}
    o1 = np.array([pos1[n] for n in a0.dof_names], int)           # the current DOFs in the changed sub-stack
    N = np.setdiff1d(np.arange(a1.n), o1)
    P = np.array([cur.index[n] for n in a0.dof_names], int)
    dZ = Z1[:, o1][:, :, o1] - Z0
    dR = R1[:, o1] - R0
    S = asm.S
    if parts.sensors:
        S = asm.S.copy()
        rows = [asm.sensor_names.index(s) for s in a1.sensor_names]
        S[np.ix_(rows, P)] = a1.S[:, o1]
    if not len(N):
        return Change(P, dZ, dR, S)
    SN = np.zeros((asm.S.shape[0], len(N)))
    if parts.sensors:
        SN[rows] = a1.S[:, N]
    return Change(P, dZ, dR, S, Z1[:, o1][:, :, N], Z1[:, N][:, :, o1], Z1[:, N][:, :, N], R1[:, N], SN)
