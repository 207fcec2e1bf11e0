r"""The direct solve of a stack with flexible bodies by its structure (:mod:`reduction.lowrank`).

A flexible stack's dynamic stiffness is

.. math:: Z(\omega) = \operatorname{blockdiag}(-\omega^2 M_{\text{rigid}},\ d(\omega))
          + \sum_a k_a(\omega)\, v_a v_a^T ,

the bodies' rigid DOFs (and massless nodes) with their mass blocks, each elastic mode with its diagonal
``d_i = omega_i^2 (1 + i eta) + 2 i zeta omega_i omega - omega^2``, and a rank-one term per spring axis
``a`` (its row ``v_a``, stiffness ``k_a(omega)``: constant or a model, times ``1 + i eta``, plus
``i omega c``). :func:`structure` reads it off the assembly and checks that it sums to the assembled
``M, C, K0, K_m`` (else the dense path is used). The elastic modes are eliminated onto the spring
axes, and the units that order the reduced system are the bodies (their rigid DOFs), the nodes, and
the connections (all axes between the same two ends). The path is taken when the plan's estimated work
is below the dense LU's (:attr:`reduction.lowrank.Plan.worth_it`); the points whose backward error
after refinement exceeds :data:`TOLERANCE` are solved again by the dense path.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from reduction.linsolve import solve_sum
from reduction.lowrank import Plan, kernel, plan, solve

#: The largest normwise backward error accepted from the structured path (a few hundred round-offs:
#: LAPACK's dense LU with one refinement step gives ~1e-16 on these systems); larger: the dense path.
TOLERANCE = 2.0**-42


class Structure(NamedTuple):
    """A flexible stack's ``Z`` as kept block, diagonal and axes (see the module docstring)."""

    plan: Plan
    Mk: np.ndarray            # (nk, nk) mass of the kept DOFs
    Me: np.ndarray            # (ne,) the elastic modes' mass, damping and stiffness diagonals
    Ce: np.ndarray
    Ke: np.ndarray
    axes: tuple               # (k0 (m,), c (m,), model index (m,) or -1, factor (m,))
    models: tuple


def _axis_terms(asm):
    """Each axis's row, constant stiffness, viscous damping and model (with its factor ``1 + i eta``)."""
    rows, k0, c, mi, fac = [], [], [], [], []
    models = list(asm.models)
    for row in asm.axes:
        ax = row.axis
        factor = 1 + 1j * ax.loss_factor
        const = ax.stiffness.is_constant
        k = ax.stiffness.dc() * factor if const else 0.0
        if not (np.any(row.v) and (k != 0 or ax.damping or not const)):
            continue
        rows.append(row.v)
        k0.append(k)
        c.append(ax.damping)
        mi.append(-1 if const else models.index(ax.stiffness))
        fac.append(0.0 if const else factor)
    return np.array(rows).reshape(-1, asm.n), np.array(k0, complex), np.array(c, float), np.array(mi, int), \
        np.array(fac, complex)


def _units(asm, stack_units, kept) -> np.ndarray:
    """A label for each kept DOF (its body or node) and each axis (the two ends of its spring)."""
    ends = {}
    out = [f"dof:{stack_units[i]}" for i in kept]
    for row in asm.axes:
        if np.any(row.v):
            key = tuple(sorted((row.spring.body_a, row.spring.body_b)))
            out.append("axes:" + ends.setdefault(key, str(len(ends))))
    return np.array(out)


def _sums_to_assembly(asm, L, k0, c, mi, fac, Ce, Ke) -> bool:
    def close(A, B):          # to round-off of the larger of the two (no absolute floor: SI entries may be tiny)
        return np.allclose(A, B, rtol=0, atol=1e-12 * max(np.abs(A).max(initial=0.0), np.abs(B).max(initial=0.0)))
    ok = close(L.T @ (c[:, None] * L) + Ce, asm.C) and close(L.T @ (k0[:, None] * L) + Ke, asm.K0)
    for j, Km in enumerate(asm.Km):
        ok = ok and close(L.T @ (np.where(mi == j, fac, 0)[:, None] * L), Km)
    return bool(ok)


def structure(asm, dof_units) -> Structure | None:
    """The structure of a flexible stack's assembly, or None (a rigid stack, no numba, or matrices that
    are not of this form).

    Parameters
    ----------
    asm : Assembly
    dof_units : sequence
        The body or node of each DOF (the elastic DOFs' labels are not used).
    """
    if asm.body_K is None or kernel() is None or not len(asm.axes):
        return None
    Ke_full, Ce_full = np.asarray(asm.body_K), np.asarray(asm.body_C)
    elastic = np.diagonal(Ke_full) != 0
    elim, kept = np.flatnonzero(elastic), np.flatnonzero(~elastic)
    off = ~np.eye(asm.n, dtype=bool)
    coupled = np.any(asm.M[np.ix_(elim, np.arange(asm.n))] * off[elim] != 0) or \
        np.any((Ke_full != 0) & off) or np.any((Ce_full != 0) & off)
    if coupled or not len(elim):
        return None
    L, k0, c, mi, fac = _axis_terms(asm)
    if not _sums_to_assembly(asm, L, k0, c, mi, fac, Ce_full, Ke_full):
        return None
    Mk = np.asarray(asm.M)[np.ix_(kept, kept)]
    pl = plan(kept, [Mk], L, _units(asm, dof_units, kept), len(asm.exc_names))
    d = np.diagonal
    return Structure(pl, Mk, d(asm.M)[elim].copy(), d(Ce_full)[elim].copy(), d(Ke_full)[elim].copy(),
                     (k0, c, mi, fac), tuple(asm.models))


def axis_stiffness(st: Structure, f: np.ndarray) -> np.ndarray:
    """``k_a(omega)`` of every axis, (nf, m)."""
    k0, c, mi, fac = st.axes
    w = 2 * np.pi * f
    k = k0[None, :] + 1j * w[:, None] * c[None, :]
    for j, model in enumerate(st.models):
        sel = mi == j
        if np.any(sel):
            k[:, sel] += model.at(f)[:, None] * fac[sel][None, :]
    return k


def solve_structured(st: Structure, asm, f: np.ndarray, refine: int = 1, threads: int | None = None):
    """The DOF responses (nf, n, n_exc) by the structure, the points it cannot vouch for
    (backward error above :data:`TOLERANCE`) by the dense path; and the number of such points."""
    w = 2 * np.pi * f
    d = -(w * w)[:, None] * st.Me + 1j * w[:, None] * st.Ce + st.Ke
    R = asm.excitation_force(f)
    X, omega = solve(st.plan, -(w * w)[None, :], d, axis_stiffness(st, f), R, refine=refine, threads=threads)
    bad = np.flatnonzero(~(omega <= TOLERANCE))
    if len(bad):
        mats = [asm.M, asm.C, asm.K0, *asm.Km]
        fb, wb = f[bad], w[bad]
        coeffs = np.array([-(wb * wb), 1j * wb, np.ones_like(wb), *[m.at(fb) for m in asm.models]], complex)
        X[bad] = solve_sum(mats, coeffs, lambda a, b: R[bad[a:b]], "dense", labels=fb, refine=refine)
    return X, len(bad)
