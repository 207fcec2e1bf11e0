"""Invariants of the direct solve over random stacks (hypothesis)."""

import numpy as np
from hypothesis import given, settings

from ssstack import assemble, frequency_response, modes
from ssstack.model.geometry import point_kinematics
from ssstack.frequency.solve import residual, solve_dofs

from strategies import stacks

F = np.logspace(-1, 3, 40)


@settings(max_examples=40, deadline=None)
@given(stacks())
def test_residual_reciprocity_and_rigid_dc(st):
    asm = assemble(st)
    X = solve_dofs(asm, F)
    assert residual(asm, F, X).max() < 1e-12
    frf = frequency_response(st, F, assembly=asm)
    # collocated pairs (f0,u0) and (f1,u1): the 2x2 receptance block is symmetric
    h01, h10 = frf.tf("u0/f1"), frf.tf("u1/f0")
    scale = max(np.abs(frf.tf("u0/f0")).max(), np.abs(frf.tf("u1/f1")).max())
    assert np.abs(h01 - h10).max() <= 1e-10 * scale
    # DC: every body follows the ground rigidly about the reference point
    X0 = solve_dofs(asm, [1e-6])[0]
    for k in range(6):
        g = np.eye(6)[k]
        for i, b in enumerate(st.bodies):
            want = np.concatenate([point_kinematics(np.subtract(b.cm, st.ground_reference)) @ g, g[3:]])
            np.testing.assert_allclose(X0[6 * i:6 * i + 6, k].real, want, atol=1e-6)


@settings(max_examples=25, deadline=None)
@given(stacks(max_bodies=5))
def test_banded_equals_dense_and_modes_are_positive(st):
    asm = assemble(st)
    Xd = solve_dofs(asm, F, "dense")
    for method in ("banded",):
        Xb = solve_dofs(asm, F, method)
        np.testing.assert_allclose(Xb, Xd, rtol=1e-8, atol=1e-10 * np.abs(Xd).max())
    m = modes(st)
    assert np.all(m.frequency_hz > 0) and np.all(m.damping_ratio >= 0)
