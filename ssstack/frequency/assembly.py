r"""Assembly of a stack's matrices.

The dynamic stiffness is

.. math::

    Z(\omega) = -\omega^2 M + i\omega C + K_0 + \sum_m k_m(\omega) K_m

where ``K_0`` collects the constant springs (with their loss factors), ``C`` the
viscous dampers and each ``K_m`` the springs that share one frequency-dependent
stiffness model ``k_m``: a stack of many identical pads has few ``K_m``, so the
frequency loop costs a few matrix additions. Ground motion ``g`` (6 DOFs of the
ground reference point) enters as the force ``G(\omega) g`` with the same split.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..model.geometry import DOF_NAMES, point_kinematics
from ..model.stack import GROUND, GroundMotion, PointLoad, Stack
from .flexible import elastic_matrices, point_blocks


@dataclass(frozen=True)
class Assembly:
    """The matrices of a stack (read-only numpy arrays).

    Attributes
    ----------
    M : (n, n) mass matrix
    C : (n, n) viscous damping
    K0 : (n, n) complex constant stiffness (loss factors included)
    Km : tuple of (n, n) complex, one per frequency-dependent model in ``models``
    models : tuple of StiffnessModel
    G0, Gc, Gm : ground-motion force matrices (n, 6), split like K
    F : (n, n_loads) generalised forces of the point loads
    S : (n_sensors, n) sensor output matrix (displacement-level)
    sensor_power : (n_sensors,) 0, 1 or 2: displacement, velocity, acceleration
    exc_names, sensor_names, dof_names : names
    exc_ground : index of each excitation into the 6 ground DOFs, or -1 for a point load
    exc_load : index of each excitation into F's columns, or -1
    axes : tuple of AxisRows, every spring axis's rows ``(v, h)`` (springs in order, axes x, y, z)
    body_C, body_K : (n, n) the flexible bodies' modal damping and stiffness, included in ``C`` and ``K0``
        (:mod:`ssstack.frequency.flexible`); None for a rigid stack
    """

    M: np.ndarray
    C: np.ndarray
    K0: np.ndarray
    Km: tuple
    models: tuple
    G0: np.ndarray
    Gc: np.ndarray
    Gm: tuple
    F: np.ndarray
    S: np.ndarray
    sensor_power: np.ndarray
    exc_names: tuple
    sensor_names: tuple
    dof_names: tuple
    exc_ground: np.ndarray
    exc_load: np.ndarray
    axes: tuple = ()
    body_C: np.ndarray | None = None
    body_K: np.ndarray | None = None

    @property
    def n(self) -> int:
        return self.M.shape[0]

    def stiffness(self, f_hz) -> np.ndarray:
        """Complex stiffness ``K0 + i w C + sum k_m K_m`` at each frequency, shape (nf, n, n)."""
        f = np.atleast_1d(np.asarray(f_hz, float))
        w = 2 * np.pi * f
        K = np.empty((len(f), self.n, self.n), dtype=complex)
        K[:] = self.K0
        K += 1j * w[:, None, None] * self.C
        for model, Km in zip(self.models, self.Km):
            K += model.at(f)[:, None, None] * Km
        return K

    def dynamic_stiffness(self, f_hz) -> np.ndarray:
        """``Z(w) = -w^2 M + K(w)``, shape (nf, n, n)."""
        f = np.atleast_1d(np.asarray(f_hz, float))
        w = 2 * np.pi * f
        return self.stiffness(f) - (w * w)[:, None, None] * self.M

    def ground_force(self, f_hz, dofs=None) -> np.ndarray:
        """Force per unit ground motion, shape (nf, n, 6), or (nf, n, len(dofs))."""
        f = np.atleast_1d(np.asarray(f_hz, float))
        cols = np.arange(6) if dofs is None else np.asarray(dofs, dtype=int)
        w = 2 * np.pi * f
        G = np.empty((len(f), self.n, len(cols)), dtype=complex)
        G[:] = self.G0[:, cols]
        Gc = self.Gc[:, cols]
        if np.any(Gc):
            G += (1j * w)[:, None, None] * Gc
        for model, Gm in zip(self.models, self.Gm):
            G += model.at(f)[:, None, None] * Gm[:, cols]
        return G

    def excitation_force(self, f_hz) -> np.ndarray:
        """Right-hand side for every excitation, shape (nf, n, n_exc): the ground columns as one product of
        the terms' coefficients (1, ``i w``, each model's ``k_m(f)``) with their stacked columns."""
        f = np.atleast_1d(np.asarray(f_hz, float))
        R = np.zeros((len(f), self.n, len(self.exc_names)), dtype=complex)
        ig = np.nonzero(self.exc_ground >= 0)[0]
        if len(ig):
            cols = self.exc_ground[ig]
            terms = [self.G0[:, cols]]
            coeffs = [np.ones(len(f), dtype=complex)]
            if np.any(self.Gc):
                terms.append(self.Gc[:, cols])
                coeffs.append(2j * np.pi * f)
            for model, Gm in zip(self.models, self.Gm):
                terms.append(Gm[:, cols])
                coeffs.append(np.asarray(model.at(f), dtype=complex))
            T = np.array(terms, dtype=complex).reshape(len(terms), -1)
            G = (np.array(coeffs).T @ T).reshape(len(f), self.n, len(ig))
            if len(ig) == R.shape[2]:
                R = G
            else:
                R[:, :, ig] = G
        il = np.nonzero(self.exc_load >= 0)[0]
        if len(il):
            R[:, :, il] = self.F[:, self.exc_load[il]]
        return R

    def dc_stiffness(self) -> np.ndarray:
        """Complex stiffness at f = 0 (the seed's DC properties)."""
        return self.stiffness([0.0])[0]


def dof_offsets(stack: Stack) -> dict:
    """First DOF index of every body (6 DOFs) and node (3 DOFs)."""
    out = {b.name: 6 * i for i, b in enumerate(stack.bodies)}
    base = stack.n_massive
    out.update({nd.name: base + 3 * i for i, nd in enumerate(stack.nodes)})
    return out


def spring_rows(stack: Stack, spring, offsets: dict | None = None):
    """For each spring axis ``(v, h)``: its elongation is ``v @ q + h @ g``
    (``q`` the DOFs, ``g`` the 6 ground DOFs at the ground reference)."""
    offsets = dof_offsets(stack) if offsets is None else offsets
    n = stack.n_dofs
    nodes = {nd.name for nd in stack.nodes}
    index = {b.name: i for i, b in enumerate(stack.bodies)}
    R = spring.axis_vectors
    ref = np.asarray(stack.ground_reference)
    ends = []                   # each end's point maps, once for the three axes
    for end, point, sign in ((spring.body_a, spring.point_a, -1.0), (spring.body_b, spring.point_b, 1.0)):
        if end == GROUND:
            ends.append((sign, None, point_kinematics(np.asarray(point) - ref)))
        elif end in nodes:
            ends.append((sign, [(offsets[end], np.eye(3))], None))
        else:
            ends.append((sign, point_blocks(stack, index[end], point), None))
    rows = []
    for j in range(3):
        e = R[:, j]
        v = np.zeros(n)
        h = np.zeros(6)
        for sign, blocks, ground in ends:
            if blocks is None:
                h += sign * e @ ground
            else:
                for o, B in blocks:
                    v[o:o + B.shape[1]] += sign * e @ B
        rows.append((v, h))
    return rows


class AxisRows(NamedTuple):
    """One spring axis of an assembly: its elongation is ``v @ q + h @ g`` (read-only arrays)."""

    spring: object
    index: int
    axis: object
    v: np.ndarray
    h: np.ndarray


def axis_rows(stack: Stack) -> tuple[AxisRows, ...]:
    """The rows of every spring axis of ``stack``, springs in order, axes x, y, z."""
    offsets = dof_offsets(stack)
    out = []
    for spring in stack.springs:
        for j, (axis, (v, h)) in enumerate(zip(spring.axes, spring_rows(stack, spring, offsets))):
            v.setflags(write=False)
            h.setflags(write=False)
            out.append(AxisRows(spring, j, axis, v, h))
    return tuple(out)


def axis_sum(axes, weights, n: int, dtype=float):
    """``(sum_a w_a v_a v_a^T, -sum_a w_a v_a h_a^T)`` over spring axes, in order, zero weights skipped.

    Parameters
    ----------
    axes : sequence of AxisRows
    weights : sequence of numbers, one per axis
    n : int
        Number of DOFs.
    dtype : numpy dtype of the sums

    Returns
    -------
    (numpy.ndarray, numpy.ndarray)
        The (n, n) stiffness-like matrix and the (n, 6) ground-force columns.
    """
    K = np.zeros((n, n), dtype=dtype)
    G = np.zeros((n, 6), dtype=dtype)
    for row, w in zip(axes, weights):
        if w:
            K += w * np.outer(row.v, row.v)
            G -= w * np.outer(row.v, row.h)
    return K, G


class _SpringMatrices(NamedTuple):
    C: np.ndarray
    Gc: np.ndarray
    K0: np.ndarray
    G0: np.ndarray
    Km: dict
    Gm: dict


def _spring_matrices(axes, n: int) -> _SpringMatrices:
    """Viscous, constant and per-model stiffness matrices (and their ground columns)."""
    C, Gc = axis_sum(axes, [row.axis.damping for row in axes], n)
    K0 = np.zeros((n, n), dtype=complex)
    G0 = np.zeros((n, 6), dtype=complex)
    Km: dict = {}
    Gm: dict = {}
    for row in axes:
        vv = np.outer(row.v, row.v)
        vh = -np.outer(row.v, row.h)
        factor = 1 + 1j * row.axis.loss_factor
        model = row.axis.stiffness
        if model.is_constant:
            k = model.dc() * factor
            if k != 0:
                K0 += k * vv
                G0 += k * vh
        else:
            if model not in Km:
                Km[model] = np.zeros((n, n), dtype=complex)
                Gm[model] = np.zeros((n, 6), dtype=complex)
            Km[model] += factor * vv
            Gm[model] += factor * vh
    return _SpringMatrices(C, Gc, K0, G0, Km, Gm)


class _Loads(NamedTuple):
    F: np.ndarray
    exc_ground: np.ndarray
    exc_load: np.ndarray


def _loads(stack: Stack) -> _Loads:
    """Point-load columns and the index of each excitation into ground DOFs or loads."""
    n = stack.n_dofs
    index = {b.name: i for i, b in enumerate(stack.bodies)}
    exc_ground, exc_load, F_cols = [], [], []
    for e in stack.excitations:
        if isinstance(e, GroundMotion):
            exc_ground.append(DOF_NAMES.index(e.dof))
            exc_load.append(-1)
        elif isinstance(e, PointLoad):
            i = index[e.body]
            col = np.zeros(n)
            d = np.asarray(e.direction)
            if e.kind == "force":
                for o, B in point_blocks(stack, i, e.point):
                    col[o:o + B.shape[1]] += B.T @ d
            else:
                col[6 * i + 3:6 * i + 6] = d
            exc_ground.append(-1)
            exc_load.append(len(F_cols))
            F_cols.append(col)
    F = np.array(F_cols).T if F_cols else np.zeros((n, 0))
    return _Loads(F, np.array(exc_ground, dtype=int), np.array(exc_load, dtype=int))


def _sensors(stack: Stack) -> tuple[np.ndarray, np.ndarray]:
    """The displacement-level sensor matrix ``S`` and each sensor's time-derivative order."""
    index = {b.name: i for i, b in enumerate(stack.bodies)}
    S = np.zeros((len(stack.sensors), stack.n_dofs))
    power = np.zeros(len(stack.sensors), dtype=int)
    for k, s in enumerate(stack.sensors):
        i = index[s.body]
        d = np.asarray(s.direction)
        if s.kind == "point":
            for o, B in point_blocks(stack, i, s.point):
                S[k, o:o + B.shape[1]] += d @ B
        else:
            S[k, 6 * i + 3:6 * i + 6] = d
        power[k] = ("displacement", "velocity", "acceleration").index(s.quantity)
    return S, power


def assemble(stack: Stack) -> Assembly:
    """Assemble the mass, stiffness, damping, excitation and sensor matrices of ``stack``.

    Parameters
    ----------
    stack : Stack

    Returns
    -------
    Assembly
    """
    n = stack.n_dofs
    M = np.zeros((n, n))
    for i, b in enumerate(stack.bodies):
        M[6 * i:6 * i + 6, 6 * i:6 * i + 6] = b.mass_matrix
    axes = axis_rows(stack)
    sm = _spring_matrices(axes, n)
    flexible = any(b.flexible is not None for b in stack.bodies)
    if flexible:                      # the elastic modes of flexible bodies (ssstack.frequency.flexible)
        Me, Ce, Ke = elastic_matrices(stack)
        M += Me
        sm = sm._replace(C=sm.C + Ce, K0=sm.K0 + Ke)
    models = tuple(sm.Km)
    loads = _loads(stack)
    S, power = _sensors(stack)
    arrays = dict(M=M, C=sm.C, K0=sm.K0, G0=sm.G0, Gc=sm.Gc, F=loads.F, S=S, sensor_power=power,
                  exc_ground=loads.exc_ground, exc_load=loads.exc_load)
    if flexible:
        arrays.update(body_C=Ce, body_K=Ke)
    for a in (*arrays.values(), *sm.Km.values(), *sm.Gm.values()):
        a.setflags(write=False)
    return Assembly(Km=tuple(sm.Km[m] for m in models), Gm=tuple(sm.Gm[m] for m in models), models=models,
                    exc_names=tuple(e.name for e in stack.excitations),
                    sensor_names=tuple(s.name for s in stack.sensors),
                    dof_names=stack.dof_names, axes=axes, **arrays)
