r"""Parametric assembly: the matrices of many variants of one stack, built from its assembly.

A sweep's variants differ from the nominal stack in a few places. Each such change is
compiled once into its effect on the assembled matrices (:func:`ssstack.frequency.assembly.assemble`):

* :class:`AxisFactor` multiplies the stiffness (with its loss factor) or the viscous
  damping of some spring axes: a rank-one update ``w v v^T`` of ``K_0``, of that axis's
  ``K_m`` or of ``C`` (and of the ground columns ``-w v h^T``);
* :class:`PointShift` moves a spring's attachment point along a global axis: the axis
  rows ``v = e^T T(r)`` are affine in the point ``r`` (``T(r) = [I, -skew(r - cm)]``), so
  the shift is ``v + delta dv``;
* :class:`MassFactor` multiplies a body's mass block (all of it, or its translational part).

:meth:`ParametricAssembly.matrices` builds a batch of variants as nominal + updates in one
vectorised step (arrays over ``(variant, ...)``), :meth:`VariantMatrices.responses` their
sensor responses ``S Z^-1 R`` over ``(variant, frequency)`` by :func:`reduction.bordered.transfer`
(bordered elimination in a compiled kernel, or batched LAPACK solves). The result is the
direct solve of each variant's assembled matrices (the same sums and the same elimination
with partial pivoting, in another order: the same to round-off).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reduction.bordered import TermSum, split_terms, transfer

from ..model.geometry import skew
from ..model.stack import GROUND
from .assembly import Assembly, axis_sum, dof_offsets
from .restraint import NULL_RTOL


@dataclass(frozen=True)
class AxisFactor:
    """Multiply spring axes' stiffness (``term="k"``) or viscous damping (``term="c"``).

    Attributes
    ----------
    axes : tuple of int
        Indices into :attr:`Assembly.axes`.
    term : {"k", "c"}
    """

    axes: tuple
    term: str = "k"


@dataclass(frozen=True)
class PointShift:
    """Move the attachment point of spring ``spring`` (index) at its ``ends`` ("a", "b")
    along global ``component`` (0, 1, 2) by the value (m)."""

    spring: int
    ends: tuple
    component: int


@dataclass(frozen=True)
class MassFactor:
    """Multiply the mass block of body ``body`` (index): all six DOFs, or only the three
    translations (``translation_only``)."""

    body: int
    translation_only: bool = False


class _Axis:
    """One spring axis: its term (0 = C, 1 = K_0, 2 + m = K_m), weights and rows."""

    def __init__(self, asm: Assembly, row):
        ax = row.axis
        model = ax.stiffness
        factor = 1 + 1j * ax.loss_factor
        self.term = 1 if model.is_constant else 2 + asm.models.index(model)
        self.w = model.dc() * factor if model.is_constant else factor
        self.c = ax.damping
        self.v, self.h = row.v, row.h


class ParametricAssembly:
    """The nominal assembly and compiled updates; :meth:`matrices` builds variants.

    Parameters
    ----------
    stack : Stack
        The nominal stack (rigid bodies, nodes, springs).
    asm : Assembly
        Its assembly.
    updates : sequence of AxisFactor, PointShift or MassFactor
        One per column of the values given to :meth:`matrices`.
    """

    def __init__(self, stack, asm: Assembly, updates):
        self.asm, self.updates = asm, tuple(updates)
        self.n = asm.n
        self.axes = [_Axis(asm, row) for row in asm.axes]
        changed = sorted({a for u in self.updates for a in _touched(u)})
        self.changed = np.array(changed, dtype=int)
        pos = {a: i for i, a in enumerate(changed)}
        self.shift = [_shift_rows(stack, u, pos) if isinstance(u, PointShift) else None for u in self.updates]
        self.pos = pos
        keep = [i for i in range(len(self.axes)) if i not in pos]
        self.base = self._base(keep)
        self.V0 = np.array([self.axes[a].v for a in changed]).reshape(len(changed), self.n)
        self.H0 = np.array([self.axes[a].h for a in changed]).reshape(len(changed), 6)
        self.term = np.array([self.axes[a].term for a in changed], dtype=int)
        self.wk = np.array([self.axes[a].w for a in changed], dtype=complex)
        self.wc = np.array([self.axes[a].c for a in changed], dtype=float)
        self.blocks = {i: slice(6 * i, 6 * i + 6) for i in range(len(stack.bodies))}

    def _base(self, keep) -> dict:
        """The sums of the unchanged axes, term by term: {term: (K, G)}."""
        n, out = self.n, {}
        axes = [self.asm.axes[i] for i in keep]
        out[0] = axis_sum(axes, [self.axes[i].c for i in keep], n)
        for t in range(1, 2 + len(self.asm.models)):
            w = [self.axes[i].w if self.axes[i].term == t else 0 for i in keep]
            out[t] = axis_sum(axes, w, n, complex)
        return out

    @property
    def n_terms(self) -> int:
        return 2 + len(self.asm.models)

    def matrices(self, values) -> "VariantMatrices":
        """The matrices of a batch of variants.

        Parameters
        ----------
        values : (n_variants, n_updates) array
            Each update's value per variant: a factor (AxisFactor, MassFactor) or a shift
            in m (PointShift).

        Returns
        -------
        VariantMatrices
        """
        x = np.asarray(values, dtype=float).reshape(-1, len(self.updates))
        nv, na = x.shape[0], len(self.changed)
        fk = np.ones((nv, na))
        fc = np.ones((nv, na))
        V = np.broadcast_to(self.V0, (nv, na, self.n)).copy()
        H = np.broadcast_to(self.H0, (nv, na, 6)).copy()
        M = self.asm.M
        for j, u in enumerate(self.updates):
            if isinstance(u, AxisFactor):
                cols = [self.pos[a] for a in u.axes]
                (fk if u.term == "k" else fc)[:, cols] *= x[:, j:j + 1]
            elif isinstance(u, PointShift):
                idx, dv, dh = self.shift[j]
                V[:, idx] += x[:, j, None, None] * dv
                H[:, idx] += x[:, j, None, None] * dh
            else:
                M = _scaled_mass(M, self.blocks[u.body], u.translation_only, x[:, j], nv)
        terms = []
        grounds = []
        for t in range(self.n_terms):
            K, G = self.base[t]
            if t == 0:
                sel = self.wc != 0
                w = (self.wc * fc)[:, sel]
            else:
                sel = self.term == t
                w = (self.wk * fk)[:, sel]
            Vs, Hs = V[:, sel], H[:, sel]
            terms.append(K + _weighted_gram(w, Vs, Vs))
            grounds.append(G - _weighted_gram(w, Vs, Hs))
        return VariantMatrices(self.asm, np.broadcast_to(M, (nv, self.n, self.n)), terms, grounds)


def _weighted_gram(w, V, U):
    """``sum_a w[:, a] V[:, a, i] U[:, a, j]`` per variant, by batched matrix products (real
    and imaginary parts of ``w`` apart: the rows are real)."""
    WV = np.swapaxes(V * w.real[:, :, None], 1, 2)
    out = WV @ U
    if np.iscomplexobj(w) and np.any(w.imag):
        out = out + 1j * (np.swapaxes(V * w.imag[:, :, None], 1, 2) @ U)
    return out


def _scaled_mass(M, block, translation_only: bool, factor, nv):
    M = np.array(np.broadcast_to(M, (nv,) + M.shape[-2:]))
    s = slice(block.start, block.start + 3) if translation_only else block
    M[:, s, s] *= factor[:, None, None]
    return M


def _touched(u) -> list:
    if isinstance(u, AxisFactor):
        return list(u.axes)
    if isinstance(u, PointShift):
        return [3 * u.spring + j for j in range(3)]
    return []


def _shift_rows(stack, u: PointShift, pos: dict):
    """Changed-axis positions and the rows' derivatives ``(dv, dh)`` per metre of shift."""
    spring = stack.springs[u.spring]
    offsets = dof_offsets(stack)
    nodes = {nd.name for nd in stack.nodes}
    e_c = np.zeros(3)
    e_c[u.component] = 1.0
    dT = np.zeros((3, 6))
    dT[:, 3:] = -skew(e_c)                     # d/dr of T(r) = [I, -skew(r)] along e_c
    R = spring.axis_vectors
    dv = np.zeros((3, stack.n_dofs))
    dh = np.zeros((3, 6))
    for end, body in (("a", spring.body_a), ("b", spring.body_b)):
        if end not in u.ends or body in nodes:
            continue                            # a node's rows do not depend on the point
        sign = -1.0 if end == "a" else 1.0
        for j in range(3):
            d = sign * R[:, j] @ dT
            if body == GROUND:
                dh[j] += d
            else:
                o = offsets[body]
                dv[j, o:o + 6] += d
    idx = [pos[3 * u.spring + j] for j in range(3)]
    return np.array(idx), dv, dh


@dataclass(frozen=True, eq=False)
class VariantMatrices:
    """The matrices of a batch of variants of one assembly.

    Attributes
    ----------
    asm : Assembly
        The nominal assembly (models, excitations, sensors).
    M : (nv, n, n)
    terms : list of (nv, n, n)
        ``C``, ``K_0``, then each model's ``K_m`` (the assembly's ``models`` order).
    grounds : list of (nv, n, 6)
        Their ground-force columns.
    """

    asm: Assembly
    M: np.ndarray
    terms: list
    grounds: list

    def coefficients(self, f: np.ndarray) -> np.ndarray:
        """(nf, n_terms) coefficients of the terms: ``i w``, 1, ``k_m(f)``."""
        w = 2 * np.pi * f
        return np.array([1j * w, np.ones_like(w), *[m.at(f) for m in self.asm.models]], dtype=complex).T

    def dc_stiffness(self) -> np.ndarray:
        """(nv, n, n) complex stiffness at f = 0 (the modes' stiffness)."""
        c = self.coefficients(np.zeros(1))[0]
        return sum(c[t] * self.terms[t] for t in range(1, len(self.terms)))

    def damping(self) -> np.ndarray:
        """(nv, n, n) viscous damping."""
        return self.terms[0]

    def restrained(self, nm: int) -> bool:
        """True when every variant passes the definiteness test of
        :func:`ssstack.frequency.restraint.check_stack` (its real DC stiffness, condensed to the
        first ``nm`` DOFs, positive definite above the null tolerance, at unit diagonal); False
        if some variant may be free or unstable (its own check then says which motion)."""
        K = self.dc_stiffness().real
        if nm < K.shape[1]:
            K = K[:, :nm, :nm] - K[:, :nm, nm:] @ np.linalg.solve(K[:, nm:, nm:], K[:, nm:, :nm])
        d = np.diagonal(K, axis1=1, axis2=2)
        if np.any(d <= NULL_RTOL * np.abs(d).max(axis=1, keepdims=True)):
            return False
        s = 1.0 / np.sqrt(d)
        try:
            np.linalg.cholesky(K * s[:, :, None] * s[:, None, :] - NULL_RTOL * np.eye(nm))
        except np.linalg.LinAlgError:
            return False
        return True

    def _stiffness_terms(self, f: np.ndarray, c):
        """The real terms of ``Z`` and their complex coefficients (:func:`reduction.bordered.split_terms`)."""
        w = 2 * np.pi * f
        return split_terms([self.M] + list(self.terms), [-(w * w)] + [c[:, t] for t in range(c.shape[1])])

    def _excitation_terms(self, c, columns):
        """The real terms of the right-hand sides of the excitations ``columns`` (indices): the
        ground-force columns of ground motions, a point load's ``F`` column (coefficient 1)."""
        asm, nv = self.asm, self.M.shape[0]
        cols = np.asarray(columns, dtype=int)
        ground, load = asm.exc_ground[cols], asm.exc_load[cols]
        mats, coefs = [], []
        if np.any(ground >= 0):
            ig = np.nonzero(ground >= 0)[0]
            for t, G in enumerate(self.grounds):
                R = np.zeros((nv, self.M.shape[1], len(cols)), dtype=G.dtype)
                R[..., ig] = G[:, :, ground[ig]]
                mats.append(R)
                coefs.append(c[:, t])
        if np.any(load >= 0):
            il = np.nonzero(load >= 0)[0]
            R = np.zeros((1, self.M.shape[1], len(cols)))
            R[0][:, il] = asm.F[:, load[il]]
            mats.append(np.broadcast_to(R, (nv,) + R.shape[1:]))
            coefs.append(np.ones(c.shape[0], dtype=complex))
        return split_terms(mats, coefs)

    def dynamic_stiffness(self, f: np.ndarray) -> np.ndarray:
        """``Z = -w^2 M + i w C + K_0 + sum_m k_m K_m``, shape (nf, nv, n, n) (frequency first)."""
        f = np.asarray(f, dtype=float)
        return TermSum(*self._stiffness_terms(f, self.coefficients(f))).block(0, self.M.shape[0])

    def excitation(self, f: np.ndarray, columns) -> np.ndarray:
        """Right-hand sides of the excitations ``columns`` (indices), shape (nf, nv, n, k)."""
        f = np.asarray(f, dtype=float)
        mats, coefs = self._excitation_terms(self.coefficients(f), columns)
        if not mats:
            return np.zeros((len(f), self.M.shape[0], self.M.shape[1], len(columns)), dtype=complex)
        return TermSum(mats, coefs).block(0, self.M.shape[0])

    def take(self, sel) -> "VariantMatrices":
        """The variants ``sel`` (a slice or indices)."""
        return VariantMatrices(self.asm, self.M[sel], [t[sel] for t in self.terms], [g[sel] for g in self.grounds])

    def responses(self, f, excitations, sensors, refine: int = 1, engine: str = "auto", threads: int = 1,
                  block_bytes: int | None = None) -> np.ndarray:
        """Sensor responses ``H[v, k, i, j]`` of sensors ``sensors`` (indices) to excitations
        ``excitations`` (indices) at ``f``, for every variant and frequency, by
        :func:`reduction.bordered.transfer`: ``S Z^-1 R`` as the Schur complement of ``Z`` in
        ``[[Z, R], [S, 0]]`` (a compiled kernel when numba is installed and ``refine == 0``),
        otherwise batched LAPACK solves with ``refine`` steps of iterative refinement, as the
        direct solve (and, with fewer sensors than excitations, for the sensors' rows of the
        symmetric ``Z``)."""
        f = np.asarray(f, dtype=float)
        js = np.asarray(sensors, dtype=int)
        c = self.coefficients(f)
        mats, coefs = self._stiffness_terms(f, c)
        rhs, rcoefs = self._excitation_terms(c, excitations)
        Y = transfer(mats, coefs, rhs, rcoefs, self.asm.S[js], symmetric=True, refine=refine, engine=engine,
                     threads=threads, block_bytes=block_bytes)
        power = self.asm.sensor_power[js]
        if np.any(power):
            Y *= (2j * np.pi * f)[None, :, None, None] ** power[None, None, :, None]
        return Y
