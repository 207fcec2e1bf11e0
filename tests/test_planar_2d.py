"""The 40 m report's 2D model (x, z, theta) against the 3D assembly.

The report (40m-stack-characterization.txt, section 4) prints the 2D equations of
motion of the 3-stage stack. Its translational equations are right but for two
typos; its rotational equations are not consistent with them (the stiffness matrix
they imply is not symmetric). Here the equations are written in the report's
notation with the corrections, derived from the same geometry, and listed in
docs/seed-notes.md:

* ``m2 x1''`` on the left of the 5th equation is ``m2 x2''``;
* ``-2 p32 Theta3`` in the ``m3 x3''`` equation is ``-2 p31 Theta3`` (the top
  plate has springs only below it, at ``p31``);
* the three ``I Theta''`` equations are re-derived (below).

Notation: ``r_i1, r_i2`` horizontal distances of the left and right spring
columns from the CM of ``m_i``; ``p_i1, p_i2`` vertical distances of the springs
below and above ``m_i`` from its CM; each stage has two springs (left, right) of
``k_x``, ``k_z``; ``Theta`` is positive when the right side goes up, i.e.
``Theta = -ry`` in ssstack's right-handed axes.
"""

import numpy as np
import pytest

from elastomers.models import Constant
from ssstack import Axis, Body, GroundMotion, Spring, Stack, assemble

Q = ["z1", "z2", "z3", "x1", "x2", "x3", "t1", "t2", "t3"]


def corrected_equations(r, p, kx, kz):
    """Right-hand sides ``k [...]`` of the corrected 2D equations, as {variable: coefficient}."""
    (r11, r12), (r21, r22), (r31, r32) = r
    (p11, p12), (p21, p22), (p31, p32) = p
    eq = {}
    eq["z1"] = {"z1": -4 * kz, "z2": 2 * kz, "zg": 2 * kz, "t1": 2 * (r11 - r12) * kz, "t2": -(r21 - r22) * kz}
    eq["z2"] = {"z2": -4 * kz, "z3": 2 * kz, "z1": 2 * kz, "t1": -(r11 - r12) * kz,
                "t2": 2 * (r21 - r22) * kz, "t3": -(r31 - r32) * kz}
    eq["z3"] = {"z3": -2 * kz, "z2": 2 * kz, "t2": -(r21 - r22) * kz, "t3": (r31 - r32) * kz}
    eq["x1"] = {"x1": -4 * kx, "x2": 2 * kx, "xg": 2 * kx, "t1": -2 * (p11 - p12) * kx, "t2": 2 * p21 * kx}
    eq["x2"] = {"x2": -4 * kx, "x3": 2 * kx, "x1": 2 * kx, "t1": -2 * p12 * kx,
                "t2": -2 * (p21 - p22) * kx, "t3": 2 * p31 * kx}
    eq["x3"] = {"x3": -2 * kx, "x2": 2 * kx, "t2": -2 * p22 * kx, "t3": -2 * p31 * kx}   # typo: p32 -> p31
    eq["t1"] = _add(
        {"xg": 2 * p11 * kx, "x1": -2 * (p11 - p12) * kx, "x2": -2 * p12 * kx,
         "t1": -2 * (p11 ** 2 + p12 ** 2) * kx, "t2": -2 * p12 * p21 * kx},
        {"zg": (r12 - r11) * kz, "z1": 2 * (r11 - r12) * kz, "z2": (r12 - r11) * kz,
         "t1": -2 * (r11 ** 2 + r12 ** 2) * kz, "t2": (r11 * r21 + r12 * r22) * kz})
    eq["t2"] = _add(
        {"x1": 2 * p21 * kx, "x2": -2 * (p21 - p22) * kx, "x3": -2 * p22 * kx,
         "t1": -2 * p12 * p21 * kx, "t2": -2 * (p21 ** 2 + p22 ** 2) * kx, "t3": -2 * p22 * p31 * kx},
        {"z1": (r22 - r21) * kz, "z2": 2 * (r21 - r22) * kz, "z3": (r22 - r21) * kz,
         "t1": (r11 * r21 + r12 * r22) * kz, "t2": -2 * (r21 ** 2 + r22 ** 2) * kz,
         "t3": (r21 * r31 + r22 * r32) * kz})
    eq["t3"] = _add(
        {"x2": 2 * p31 * kx, "x3": -2 * p31 * kx, "t2": -2 * p22 * p31 * kx, "t3": -2 * p31 ** 2 * kx},
        {"z2": (r32 - r31) * kz, "z3": -(r32 - r31) * kz, "t2": (r22 * r32 + r21 * r31) * kz,
         "t3": -(r31 ** 2 + r32 ** 2) * kz})
    return eq


def printed_theta1(r, p, kx, kz):
    """The report's I1 Theta1'' equation exactly as printed."""
    (r11, r12), (r21, r22), _ = r
    (p11, p12), (p21, p22), _ = p
    return _add(
        {"xg": (p11 + p12) * kx, "x1": -(p11 + p12 - p22 - p21) * kx, "x2": -(p21 + p22) * kx,
         "t1": -(p12 ** 2 + p11 * p12 + p12 * p22 + p12 * p21) * kx, "t2": -(p22 ** 2 + p21 * p22) * kx},
        {"zg": (-r11 + r12) * kz, "z1": (r11 - r12 + r21 - r22) * kz, "z2": -(r21 - r22) * kz,
         "t1": -(r11 ** 2 + r12 ** 2 + r11 * r21 + r12 * r22) * kz, "t2": (r21 ** 2 + r22 ** 2) * kz})


def _add(a, b):
    out = dict(a)
    for k, v in b.items():
        out[k] = out.get(k, 0.0) + v
    return out


def _matrices(eq):
    K = np.array([[-eq[row].get(col, 0.0) for col in Q] for row in Q])
    B = np.array([[eq[row].get(g, 0.0) for g in ("xg", "zg")] for row in Q])
    return K, B


GEOM = dict(XL=-0.12, XR=0.13, cm_x=(-0.031, -0.027, 0.004), cm_z=(0.035, 0.08, 0.127),
            spring_z=(0.0127, 0.057, 0.1143), kx=5.1e3, kz=5.4e4, m=(6.3, 6.2, 5.35), Iyy=(0.08, 0.075, 0.05))


def planar_stack(g=GEOM):
    bodies = []
    for i in range(3):
        J = ((0.07 + 0.01 * i, 0, 0), (0, g["Iyy"][i], 0), (0, 0, 0.1 + 0.01 * i))
        bodies.append(Body(f"m{i + 1}", g["m"][i], (g["cm_x"][i], 0.0, g["cm_z"][i]), J))
    springs = []
    for s in range(3):
        lower = "ground" if s == 0 else f"m{s}"
        upper = f"m{s + 1}"
        for col, X in (("L", g["XL"]), ("R", g["XR"])):
            for side, y in (("a", 0.1), ("b", -0.1)):
                # two pads of k/2 at +-y make one 2D spring of k at each column
                axes = (Axis(Constant(g["kx"] / 2)), Axis(Constant(3e3)), Axis(Constant(g["kz"] / 2)))
                springs.append(Spring(f"s{s + 1}{col}{side}", lower, upper, (X, y, g["spring_z"][s]),
                                      (X, y, g["spring_z"][s]), axes))
    exc = (GroundMotion("x_g", "x"), GroundMotion("z_g", "z"))
    return Stack("planar", tuple(bodies), tuple(springs), exc)


def report_geometry(g=GEOM):
    r = [(g["cm_x"][i] - g["XL"], g["XR"] - g["cm_x"][i]) for i in range(3)]
    p = []
    for i in range(3):
        below = g["cm_z"][i] - g["spring_z"][i]
        above = g["spring_z"][i + 1] - g["cm_z"][i] if i < 2 else np.nan
        p.append((below, above))
    return r, p


def _planar_3d():
    asm = assemble(planar_stack())
    # q2d -> q3d: z_i, x_i, Theta_i = -ry_i
    P = np.zeros((18, 9))
    for i in range(3):
        P[6 * i + 2, i] = 1.0
        P[6 * i + 0, 3 + i] = 1.0
        P[6 * i + 4, 6 + i] = -1.0
    K = P.T @ asm.K0.real @ P
    M = P.T @ asm.M @ P
    B = P.T @ asm.G0.real[:, [0, 2]]
    return K, M, B, asm, P


def test_3d_assembly_reproduces_the_corrected_2d_equations():
    r, p = report_geometry()
    p = [(a, 0.0 if np.isnan(b) else b) for a, b in p]
    K2, B2 = _matrices(corrected_equations(r, p, GEOM["kx"], GEOM["kz"]))
    K3, M3, B3, _, _ = _planar_3d()
    scale = np.abs(K2).max()
    np.testing.assert_allclose(K3, K2, atol=1e-12 * scale)
    np.testing.assert_allclose(B3, B2, atol=1e-12 * scale)
    np.testing.assert_allclose(np.diag(M3), list(GEOM["m"]) * 2 + list(GEOM["Iyy"]), rtol=1e-14)
    np.testing.assert_allclose(K2, K2.T, atol=1e-12 * scale)


def test_planar_motion_decouples_from_out_of_plane_motion():
    _, _, _, asm, P = _planar_3d()
    K = asm.K0.real
    out = np.setdiff1d(np.arange(18), np.nonzero(P.any(axis=1))[0])
    inplane = np.nonzero(P.any(axis=1))[0]
    assert np.abs(K[np.ix_(inplane, out)]).max() < 1e-12 * np.abs(K).max()


def test_the_printed_theta_equation_is_not_consistent_with_the_translational_ones():
    """The report's I1 Theta1'' equation, as printed, breaks the symmetry of K:
    its z1 coefficient (r11 - r12 + r21 - r22) k_z is not the Theta1 coefficient
    2 (r11 - r12) k_z of the m1 z1'' equation, and so on."""
    r, p = report_geometry()
    p = [(a, 0.0 if np.isnan(b) else b) for a, b in p]
    good = corrected_equations(r, p, GEOM["kx"], GEOM["kz"])
    printed = printed_theta1(r, p, GEOM["kx"], GEOM["kz"])
    assert printed["z1"] != pytest.approx(good["z1"]["t1"], rel=1e-3)
    assert good["t1"]["z1"] == pytest.approx(good["z1"]["t1"], rel=1e-12)
    # the printed one agrees where the geometry hides the difference: ground terms
    assert printed["zg"] == pytest.approx(good["t1"]["zg"], rel=1e-12)
