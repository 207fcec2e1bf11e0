"""The structured direct solve of flexible stacks (reduction.lowrank, ssstack.frequency.structured) against
the dense LU solve of the same assembled Z (the ground truth): the bundled flexible example, variants with
constant, lossy and viscous axes and with one flexible body, random chains and trees of bodies at the
linear-algebra level, and the points where the structured path cannot vouch for its result (a dashpot's
zero stiffness at 0 Hz) re-solved by the dense path."""

from dataclasses import replace

import numpy as np
import pytest

from reduction.lowrank import kernel, plan, solve
from ssstack import example, frequency_response
from ssstack.frequency.assembly import assemble
from ssstack.frequency.solve import solve_dofs, structure_of
from ssstack.frequency.structured import TOLERANCE, solve_structured
from ssstack.model.stack import Axis

pytestmark = pytest.mark.skipif(kernel() is None, reason="the structured solve needs numba")

F = np.r_[0.0, 1e-3, np.logspace(-1, 3, 150)]


def _assert_tf_close(Y, Yd, tol=1e-12):
    """Each TF within ``tol`` of its peak; a TF that vanishes by symmetry (peak below 1e-9 of its
    excitation's largest response) within ``tol`` of that."""
    peak = np.abs(Yd).max(axis=0)
    largest = peak.max(axis=0, keepdims=True)
    scale = np.where(peak < 1e-9 * largest, largest, peak)
    err = np.abs(Y - Yd).max(axis=0)
    assert np.all(err <= tol * scale), (err / scale).max()


def _coarse(stack):
    return replace(stack, bodies=tuple(
        replace(b, flexible=replace(b.flexible, mesh_size=0.0254 * 2.75, mesh_divisions=1))
        if b.flexible is not None else b for b in stack.bodies))


@pytest.fixture(scope="module")
def coarse():
    return _coarse(example("40m-cubes-flexible"))


def test_bundled_flexible_example_takes_the_structured_path_and_equals_the_dense_solve():
    st = example("40m-cubes-flexible")
    asm = assemble(st)
    s = structure_of(asm)
    assert s is not None and s.plan.worth_it
    assert sum(s.plan.groups) == 18 + 36                 # 3 x 6 rigid DOFs + 12 pads x 3 axes (51 modes eliminated)
    X, n_dense = solve_structured(s, asm, F)
    assert n_dense == 0
    Xd = solve_dofs(asm, F, "dense")
    _assert_tf_close(asm.S @ X, asm.S @ Xd)
    Y = frequency_response(st, F, assembly=asm).values       # the default path is the structured one
    np.testing.assert_array_equal(Y[:, :, :], frequency_response(st, F, assembly=asm, method="structured").values)
    _assert_tf_close(Y, frequency_response(st, F, assembly=asm, method="dense").values)


def _lossy_axes(stack):
    """Half the pads constant (with a loss factor), a quarter with a viscous damper added."""
    springs = []
    for i, s in enumerate(stack.springs):
        if i % 2:
            axes = tuple(Axis(a.stiffness.dc(), damping=(30.0 if i % 4 == 1 else 0.0), loss_factor=0.05)
                         for a in s.axes)
            s = replace(s, axes=axes)
        springs.append(s)
    return replace(stack, springs=tuple(springs))


@pytest.mark.parametrize("variant", ["coarse", "lossy", "top-only"])
def test_variants_equal_the_dense_solve(coarse, variant):
    st = {"coarse": coarse, "lossy": _lossy_axes(coarse),
          "top-only": replace(coarse, bodies=tuple(b if b.name == "top" else replace(b, flexible=None)
                                                   for b in coarse.bodies))}[variant]
    asm = assemble(st)
    s = structure_of(asm)
    assert s is not None
    X, n_dense = solve_structured(s, asm, F)
    assert n_dense == 0
    _assert_tf_close(asm.S @ X, asm.S @ solve_dofs(asm, F, "dense"))


def test_a_dashpot_at_zero_hz_falls_back_to_the_dense_path(coarse):
    """A spring with only a viscous damper has zero stiffness at 0 Hz: the reduced system needs 1/k there,
    so that point is flagged and solved by the dense LU; the others stay structured."""
    pad = coarse.springs[5]
    dashpot = replace(pad, name="dashpot", axes=(Axis(0.0, damping=50.0),) * 3)
    st = replace(coarse, springs=coarse.springs + (dashpot,))
    asm = assemble(st)
    s = structure_of(asm)
    assert s is not None
    X, n_dense = solve_structured(s, asm, F)
    assert n_dense == 1                                    # f = 0 only
    _assert_tf_close(asm.S @ X, asm.S @ solve_dofs(asm, F, "dense"))


def _random_chain(rng, parents, n_modes, nf=40, massless=()):
    """Bodies (6 rigid DOFs with a random SPD mass, some elastic modes; ``massless``: none, like a node)
    joined to their parents (-1: the ground) by 7-8 random axes each; Z = blockdiag(-w^2 M, d) + L^T diag(k) L
    and a dense copy."""
    nb = len(parents)
    ne = sum(n_modes)
    n = 6 * nb + ne
    eo = 6 * nb + np.r_[0, np.cumsum(n_modes)]
    rows, units = [], []
    for b, p in enumerate(parents):
        for _ in range(rng.integers(7, 9)):             # enough to restrain the six rigid DOFs at 0 Hz
            v = np.zeros(n)
            for body in (b, p):
                if body >= 0:
                    v[6 * body:6 * body + 6] = rng.standard_normal(6)
                    v[eo[body]:eo[body + 1]] = rng.standard_normal(n_modes[body])
            rows.append(v)
            units.append(f"axes:{b}")
    L = np.array(rows)
    M = np.zeros((6 * nb, 6 * nb))
    for b in range(nb):
        G = rng.standard_normal((6, 6))
        M[6 * b:6 * b + 6, 6 * b:6 * b + 6] = 0.0 if b in massless else G @ G.T + 6 * np.eye(6)
    f = np.r_[0.0, np.logspace(-1, 1.5, nf - 1)]
    w = 2 * np.pi * f
    om = rng.uniform(2, 40, ne) * 2 * np.pi
    d = om ** 2 * (1 + 0.02j) - (w * w)[:, None] + 2j * 0.01 * om * w[:, None]
    k = rng.uniform(100, 1000, len(L)) * (1 + 0.1j) + 1j * w[:, None] * rng.uniform(0, 2, len(L))
    R = rng.standard_normal((nf, n, 2)) + 1j * rng.standard_normal((nf, n, 2))
    Z = np.zeros((nf, n, n), complex)
    Z[:, :6 * nb, :6 * nb] = -(w * w)[:, None, None] * M
    Z[:, np.arange(6 * nb, n), np.arange(6 * nb, n)] = d
    Z += np.einsum("ai,fa,aj->fij", L, k, L)
    units = [f"dof:{i // 6}" for i in range(6 * nb)] + units
    return (np.arange(6 * nb), [M], L, np.array(units)), (-(w * w)[None, :], d, k, R), Z


@pytest.mark.parametrize("parents,n_modes,massless", [((-1, 0, 1), (5, 7, 2), ()),          # a chain
                                                      ((-1, 0, 0, 1), (4, 3, 6, 0), ()),     # a tree, a rigid body
                                                      ((-1, 0, 1), (3, 0, 4), (1,)),       # a massless link
                                                      ((-1,), (9,), ())])
def test_random_structures_equal_the_dense_solve(parents, n_modes, massless):
    rng = np.random.default_rng(len(parents))
    (kept, mats, L, units), (cb, d, k, R), Z = _random_chain(rng, parents, n_modes, massless=massless)
    pl = plan(kept, mats, L, units, R.shape[2])
    X, omega = solve(pl, cb, d, k, R)
    ref = np.linalg.solve(Z, R)
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-11 * np.abs(ref).max())
    assert np.all(omega <= TOLERANCE)
    two, _ = solve(pl, cb, d, k, R, threads=2)
    np.testing.assert_array_equal(X, two)                 # the same tiles, bit for bit


def test_a_vanishing_axis_stiffness_is_flagged():
    rng = np.random.default_rng(5)
    (kept, mats, L, units), (cb, d, k, R), _ = _random_chain(rng, (-1, 0), (3, 4))
    k = k.copy()
    k[7, 2] = 0.0                                          # axis 2 has no stiffness at point 7
    _, omega = solve(plan(kept, mats, L, units, R.shape[2]), cb, d, k, R)
    assert np.isinf(omega[7]) and np.all(omega[np.arange(len(omega)) != 7] <= TOLERANCE)


def test_a_near_singular_elimination_is_flagged_by_the_true_backward_error():
    """An elastic mode's diagonal at point 7 shrunk to 1e-14 of itself (``Z`` stays regular through its
    axes): eliminating it first loses the solution, one refinement step cannot recover it, and the
    backward error reported is the one of the returned solution against the dense ``Z`` (numpy's residual,
    the same bound of ``|Z|``: the sum of the terms' moduli), so the point goes to the dense path."""
    rng = np.random.default_rng(5)
    (kept, mats, L, units), (cb, d, k, R), Z = _random_chain(rng, (-1, 0), (3, 4))
    d, Z, e = d.copy(), Z.copy(), len(kept)                # the first eliminated unknown
    Z[7, e, e] -= d[7, 0] * (1 - 1e-14)
    d[7, 0] *= 1e-14
    X, omega = solve(plan(kept, mats, L, units, R.shape[2]), cb, d, k, R)
    S = R - np.einsum("fij,fjq->fiq", Z, X)
    nk = len(kept)
    rows = np.zeros((len(d), Z.shape[1]))
    rows[:, :nk] = np.abs(cb[0])[:, None] * np.abs(mats[0]).sum(axis=1)[None, :]
    rows[:, nk:] += np.abs(d)
    rows += (np.abs(k) * np.abs(L).sum(axis=1)[None, :]) @ np.abs(L)
    one = lambda A: (np.abs(A.real) + np.abs(A.imag)).max(axis=1)     # noqa: E731  (inf-norm, |re| + |im|)
    true = (one(S) / (rows.max(axis=1)[:, None] * one(X) + one(R))).max(axis=1)
    assert omega[7] > 1e3 * TOLERANCE
    np.testing.assert_allclose(omega[7], true[7], rtol=1e-6)
    others = np.arange(len(d)) != 7
    assert np.all(omega[others] <= TOLERANCE) and np.all(true[others] <= TOLERANCE)


@pytest.mark.parametrize("groups", [1, 16])
def test_h_by_groups_of_modes_or_one_dense_product_equals_the_dense_solve(monkeypatch, groups):
    """``H`` formed by the groups of eliminated unknowns sharing their pairs of axes (a tree of four bodies:
    four groups) or, above :data:`reduction.lowrank.H_GROUPS` groups, by one dense product."""
    from reduction import lowrank

    monkeypatch.setattr(lowrank, "H_GROUPS", groups)
    rng = np.random.default_rng(11)
    (kept, mats, L, units), (cb, d, k, R), Z = _random_chain(rng, (-1, 0, 0, 1), (4, 3, 6, 2))
    pl = plan(kept, mats, L, units, R.shape[2])
    assert len(pl.arrays.hrp) - 1 == (1 if groups == 1 else 4)
    X, omega = solve(pl, cb, d, k, R)
    ref = np.linalg.solve(Z, R)
    np.testing.assert_allclose(X, ref, rtol=0, atol=1e-11 * np.abs(ref).max())
    assert np.all(omega <= TOLERANCE)
