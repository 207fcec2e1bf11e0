r"""Frequency response of a sparse descriptor pencil by structured elimination.

``(sE - A) x = B u`` is written as :math:`Z(s) = \sum_t c_t(s) M_t` with sparse
``M_t``. Each stage of an elimination plan is a set ``J`` of states and a set ``R`` of
equations, paired one to one, with ``Z[R, J]`` diagonal for every ``s``; it is
eliminated exactly by the Schur complement

.. math:: Z' = Z_{\bar R \bar J} - Z_{\bar R J} \,\mathrm{diag}(d(s))^{-1} Z_{R \bar J},

which stays a short sum of sparse matrices with scalar coefficient functions of
``s``: states with the same diagonal ``d_j(s)`` are handled together. For a
realized stack the internal states of the elastomers go first (pivot
``c s + k2``), then the velocities, each from its body's kinematic equation ``q' = v + ...``
(pivot ``-1``: recovering a velocity from its own equation ``s M v = ...`` would
divide by ``s`` and lose it to cancellation at low frequency), and what remains is the
stack's second-order, banded system ``s^2 M + s C + K`` in the displacements, solved by :func:`reduction.linsolve.solve_sum`; the eliminated
states are recovered by back substitution. The plan comes with the system
(``DescriptorSystem.plan``; :func:`ssstack.realization.realize` writes it): a
system without one is solved whole. Everything is vectorised over
frequencies; no state space is ever inverted, so the result is exact to
round-off (with iterative refinement on the reduced system).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np
from scipy import sparse

from .linsolve import solve_sum


class _Coefs:
    """The coefficient functions of ``s`` of an elimination, independent of the frequencies: each
    is a monomial, a sorted tuple of ``(atom, power)`` (atom 0 is ``s``; atom ``k > 0`` is
    ``1 / pivot_k(s)``, a stage's pivot, ``sum_t value_t mono_t(s)``); constant factors live in the
    matrices. Evaluated at the frequencies of each solve."""

    def __init__(self):
        self.pivots: list = []              # atom k > 0: [(value, mono), ...]

    @staticmethod
    def mul(*monos):
        powers: dict = {}
        for mono in monos:
            for atom, k in mono:
                powers[atom] = powers.get(atom, 0) + k
        return tuple(sorted((a, k) for a, k in powers.items() if k))

    def inverse(self, expr):
        """``(scalar, mono)`` with ``scalar * mono(s) = 1 / sum_t value_t mono_t(s)``."""
        expr = [(v, mono) for v, mono in expr if v != 0]
        if not expr:
            raise np.linalg.LinAlgError("elimination plan: a pivot vanishes on the frequency grid")
        if len(expr) == 1:
            v, mono = expr[0]
            return 1.0 / v, tuple((a, -k) for a, k in mono)
        self.pivots.append(expr)
        return 1.0, ((len(self.pivots), 1),)

    def evaluate(self, s, monos):
        """``(len(monos), nf)`` values at ``s``."""
        atoms = [np.asarray(s, dtype=complex)]
        for expr in self.pivots:
            d = sum(v * self._value(atoms, mono, len(s)) for v, mono in expr)
            if not np.all(np.abs(d) > 0):
                raise np.linalg.LinAlgError("elimination plan: a pivot vanishes on the frequency grid")
            atoms.append(1.0 / d)
        out = np.array([self._value(atoms, mono, len(s)) for mono in monos]).reshape(len(monos), len(s))
        if not np.all(np.isfinite(out)):
            raise np.linalg.LinAlgError("elimination plan: a pivot vanishes on the frequency grid")
        return out

    @staticmethod
    def _value(atoms, mono, nf):
        v = np.ones(nf, dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore"):
            for a, k in mono:
                v = v * atoms[a] ** k
        return v


@dataclass
class _Stage:
    rows: np.ndarray        # pivot rows (local indices at this stage), grouped by pivot
    cols: np.ndarray        # eliminated states, paired with ``rows``
    keep_rows: np.ndarray
    keep_cols: np.ndarray
    groups: list            # [(start, end, scalar, mono)]: 1 / pivot of states start:end
    ZJr: list               # [(sparse |J| x |keep_cols|, mono)]
    bJ: list                # [(dense |J| x m, mono)]


def _merge(terms):
    """Add up terms of the same monomial; drop empty ones."""
    out: dict = {}
    for M, c in terms:
        out[c] = out[c] + M if c in out else M
    return [(M, c) for c, M in out.items() if (M.nnz if sparse.issparse(M) else np.any(M))]


def _stage_indices(row_index, col_index, stage_rows, stage_cols):
    """The local positions ``(R, J)`` of a stage's rows and states among those left."""
    stage_rows, stage_cols = np.asarray(stage_rows, dtype=int), np.asarray(stage_cols, dtype=int)
    pos_r = {g: k for k, g in enumerate(row_index)}
    pos_c = {g: k for k, g in enumerate(col_index)}
    try:
        R = np.array([pos_r[g] for g in stage_rows], dtype=int)
        J = np.array([pos_c[g] for g in stage_cols], dtype=int)
    except KeyError:
        raise ValueError("elimination plan: a stage names a row or state that is not there") from None
    if len(R) != len(J) or len(set(R)) != len(R) or len(set(J)) != len(J):
        raise ValueError("elimination plan: a stage needs as many distinct rows as states")
    return R, J


def _stage_pivots(terms, R, J):
    """Each term's diagonal on ``Z[R, J]``: (T, |J|)."""
    piv = []
    for M, _ in terms:
        sub = M[R][:, J].tocoo()
        if np.any(sub.data[sub.row != sub.col]):
            raise ValueError("elimination plan: a stage's pivots are coupled to each other")
        dg = np.zeros(len(J))
        on = sub.row == sub.col
        np.add.at(dg, sub.row[on], sub.data[on])
        piv.append(dg)
    return np.array(piv).reshape(len(terms), len(J))


def _eliminate(coefs: _Coefs, terms, rhs, R, J, n_rows: int, n_cols: int):
    """Eliminate one stage by its Schur complement: ``(stage, terms, rhs)`` of what is left.

    The stage's states are ordered by their pivot (states with the same diagonal together), so
    that each group is a contiguous block of columns of ``Z[kr, J]`` (CSC) and of rows of
    ``Z[R, kc]`` (CSR): sliced without fancy indexing."""
    diag = _stage_pivots(terms, R, J)
    _, group_of = np.unique(diag.T, axis=0, return_inverse=True)
    order = np.argsort(group_of.ravel(), kind="stable")
    R, J, diag = R[order], J[order], diag[:, order]
    bounds = np.flatnonzero(np.diff(group_of.ravel()[order])) + 1
    starts, ends = np.concatenate([[0], bounds]), np.concatenate([bounds, [len(J)]])
    kr = np.setdiff1d(np.arange(n_rows), R)
    kc = np.setdiff1d(np.arange(n_cols), J)
    ZrJ = [(M[kr][:, J].tocsc(), c) for M, c in terms]
    ZJr = [(M[R][:, kc].tocsr(), c) for M, c in terms]
    new = [(M[kr][:, kc], c) for M, c in terms]
    new_rhs = [(Rm[kr], c) for Rm, c in rhs]
    rhs_R = [(Rm[R], c) for Rm, c in rhs]
    groups = []
    for a, b in zip(starts, ends):
        g, gm = coefs.inverse([(diag[t, a], c) for t, (_, c) in enumerate(terms)])
        groups.append((a, b, g, gm))
        for Mt, ct in ZrJ:
            Mt_g = Mt[:, a:b]
            if Mt_g.nnz == 0:
                continue
            for Mu, cu in ZJr:
                prod = (Mt_g @ Mu[a:b]).tocsr()
                if prod.nnz:
                    new.append((-g * prod, coefs.mul(ct, cu, gm)))
            for Rm, cr in rhs_R:
                prod = Mt_g @ Rm[a:b]
                if np.any(prod):
                    new_rhs.append((-g * np.asarray(prod), coefs.mul(ct, cr, gm)))
    stage = _Stage(R, J, kr, kc, groups, ZJr, rhs_R)
    return stage, _merge(new), _merge(new_rhs)


class Elimination:
    """The stages of an elimination plan carried out once, for any frequencies: the reduced
    system's matrices and right-hand sides with their coefficient functions of ``s``, and what
    the back substitution needs (:func:`structured_solve` at each call of :meth:`solve`).

    Parameters
    ----------
    E, A, B : arrays
    plan : sequence of (rows, states) pairs of index sequences
        Stage by stage, the states to eliminate and the equations (rows) that give them:
        ``Z[rows, states]`` must be diagonal (row ``rows[k]`` pivots on state ``states[k]``) once
        the earlier stages are gone.
    """

    def __init__(self, E, A, B, plan):
        n = np.shape(E)[0]
        self.n, self.m = n, np.shape(B)[1]
        self.coefs = _Coefs()
        terms = _merge([(sparse.csr_matrix(E), ((0, 1),)), (-sparse.csr_matrix(A), ())])
        rhs = [(np.asarray(B, dtype=float), ())]
        row_index, col_index = np.arange(n), np.arange(n)
        self.stages: list[_Stage] = []
        for stage_rows, stage_cols in plan:
            R, J = _stage_indices(row_index, col_index, stage_rows, stage_cols)
            stage, terms, rhs = _eliminate(self.coefs, terms, rhs, R, J, len(row_index), len(col_index))
            self.stages.append(stage)
            row_index, col_index = row_index[stage.keep_rows], col_index[stage.keep_cols]
        self.mats = [M.toarray() for M, _ in terms]
        self.monos = [c for _, c in terms]
        self.rhs = rhs
        self.kept = col_index

    def solve(self, s, *, labels=None, C=None):
        """``(sE - A)^-1 B`` (or ``C (sE - A)^-1 B``) at every ``s``; see :func:`structured_solve`."""
        s = np.asarray(s, dtype=complex)
        nf = len(s)
        coeffs = self.coefs.evaluate(s, self.monos)
        rhs = [(Rm, v) for (Rm, _), v in zip(self.rhs, self.coefs.evaluate(s, [c for _, c in self.rhs]))]
        X = solve_sum(self.mats, coeffs, partial(_rhs_sum, rhs, len(self.kept), self.m), labels=labels)
        if C is None:
            return self._back_substitute(X, s)
        C = np.asarray(C, dtype=float)
        outside = np.ones(self.n, dtype=bool)
        outside[self.kept] = False
        if not np.any(C[:, outside]):          # C reads only the states left: no back substitution
            return C[:, self.kept] @ X
        return C @ self._back_substitute(X, s)

    def _back_substitute(self, X, s):
        """Recover the eliminated states stage by stage, the last first."""
        nf, m = len(s), X.shape[2]
        for st in reversed(self.stages):
            full = np.empty((nf, len(st.cols) + len(st.keep_cols), m), dtype=complex)
            full[:, st.keep_cols] = X
            xr = X.transpose(1, 0, 2).reshape(len(st.keep_cols), -1)
            acc = np.zeros((len(st.cols), nf, m), dtype=complex)
            for (Rm, _), c in zip(st.bJ, self.coefs.evaluate(s, [c for _, c in st.bJ])):
                acc += c[None, :, None] * Rm[:, None, :]
            for (M, _), c in zip(st.ZJr, self.coefs.evaluate(s, [c for _, c in st.ZJr])):
                if M.nnz:
                    acc -= c[None, :, None] * (M @ xr).reshape(len(st.cols), nf, m)
            inv = self.coefs.evaluate(s, [gm for *_, gm in st.groups])
            for (a, b, g, _), v in zip(st.groups, inv):
                acc[a:b] *= g * v[None, :, None]
            full[:, st.cols] = acc.transpose(1, 0, 2)
            X = full
        return X


def _rhs_sum(rhs, n_rows: int, m: int, a: int, b: int):
    """The right-hand side ``sum_t c_t R_t`` at frequencies ``a:b``, shape (b - a, n_rows, m)."""
    out = np.zeros((b - a, n_rows, m), dtype=complex)
    for R, c in rhs:
        out += c[a:b, None, None] * R
    return out


def structured_solve(E, A, B, s, plan, *, labels=None, C=None):
    """``(sE - A)^-1 B`` (or ``C (sE - A)^-1 B``) at every ``s`` by eliminating the stages of ``plan``
    (:class:`Elimination`; keep one to solve again at other frequencies without redoing the stages).

    Parameters
    ----------
    E, A, B : arrays
    s : (nf,) complex
    plan : sequence of (rows, states) pairs of index sequences
        Stage by stage, the states to eliminate and the equations (rows) that
        give them: ``Z[rows, states]`` must be diagonal (row ``rows[k]`` pivots on
        state ``states[k]``) once the earlier stages are gone, with a pivot that
        does not vanish on the frequency grid.
    labels : optional
        (nf,) names of the frequency points in the error messages of :func:`reduction.linsolve.solve_sum`.
    C : (p, n) array, optional
        Return ``C X`` instead of the states ``X``: when ``C`` reads only states that are left after
        the elimination (the displacements of a stack), nothing is recovered by back substitution.

    Returns
    -------
    (nf, n, m) complex array, or (nf, p, m) with ``C``
    """
    return Elimination(E, A, B, plan).solve(s, labels=labels, C=C)
