"""The direct frequency solve against closed-form answers, reciprocity and its residual."""

import numpy as np
import pytest

from elastomers.models import Constant, FourPole
from ssstack import (Axis, GroundMotion, PointLoad, Sensor, Spring, Stack, assemble, example,
                     example_names, frequency_response)
from ssstack.model.geometry import point_kinematics, skew
from ssstack.frequency.solve import residual, solve_dofs

from conftest import box_body, four_springs, sdof_stack

F = np.logspace(-2, 3, 400)


@pytest.mark.parametrize("cz,eta", [(0.0, 0.0), (25.0, 0.0), (0.0, 0.1), (25.0, 0.05)])
def test_sdof_transmissibility_and_receptance(cz, eta):
    m, k = 10.0, 1e4
    frf = frequency_response(sdof_stack(m, k, cz, eta), F)
    w = 2 * np.pi * F
    kc = k * (1 + 1j * eta) + 1j * w * cz
    den = kc - w * w * m
    np.testing.assert_allclose(frf.tf("z/z_g"), kc / den, rtol=1e-11)
    np.testing.assert_allclose(frf.tf("z/fz"), 1 / den, rtol=1e-11)
    # acceleration sensor: -w^2 times displacement
    np.testing.assert_allclose(frf.tf("a_z/fz"), -w * w / den, rtol=1e-11)


def test_two_mass_chain():
    m1, m2, k1, k2 = 8.0, 3.0, 2e4, 5e3
    b1, b2 = box_body("m1", m1, (0, 0, 0.1)), box_body("m2", m2, (0, 0, 0.3))
    springs = four_springs("a", "ground", "m1", 0.1, 1e3, 1e3, k1 / 4) + \
        four_springs("b", "m1", "m2", 0.3, 1e3, 1e3, k2 / 4)
    st = Stack("chain", (b1, b2), tuple(springs), (GroundMotion("z_g", "z"),),
               (Sensor.dof("z1", b1, "z"), Sensor.dof("z2", b2, "z")))
    frf = frequency_response(st, F)
    w2 = (2 * np.pi * F) ** 2
    det = (k1 + k2 - w2 * m1) * (k2 - w2 * m2) - k2 * k2
    np.testing.assert_allclose(frf.tf("z1/z_g"), k1 * (k2 - w2 * m2) / det, rtol=1e-10)
    np.testing.assert_allclose(frf.tf("z2/z_g"), k1 * k2 / det, rtol=1e-10)


def test_static_compliance_at_a_corner():
    """f -> 0: z at a corner per unit z force there = 1/K + y^2/K_rx + x^2/K_ry.

    The springs sit below the CM, so rx couples with y (and ry with x) through the
    horizontal stiffness; under a pure moment the body is free to translate, and the
    effective rocking stiffness is K_rx - K_y,rx^2 / K_y = 4 kz b^2: the horizontal
    springs drop out.
    """
    kz, ky, kx = 4e4, 1e4, 1e4
    a, b, h = 0.2, 0.15, -0.05  # springs below the CM
    body = box_body("t", 20.0, (0, 0, 0))
    springs = four_springs("s", "ground", "t", h, kx, ky, kz, a, b)
    p = (0.25, 0.18, 0.05)
    st = Stack("c", (body,), tuple(springs), (PointLoad("fz", "t", p, (0, 0, 1)),),
               (Sensor("zc", "t", "point", p, (0, 0, 1)),))
    K = 4 * kz
    K_rx = 4 * kz * b * b + 4 * ky * h * h - (4 * ky * h) ** 2 / (4 * ky)
    K_ry = 4 * kz * a * a + 4 * kx * h * h - (4 * kx * h) ** 2 / (4 * kx)
    expected = 1 / K + p[1] ** 2 / K_rx + p[0] ** 2 / K_ry
    got = frequency_response(st, [1e-6]).tf("zc/fz")[0]
    assert got.real == pytest.approx(expected, rel=1e-9)


def test_point_kinematics_is_small_rotation_cross_product():
    rng = np.random.default_rng(1)
    for _ in range(10):
        r, t, th = rng.normal(size=(3, 3))
        q = np.concatenate([t, th])
        np.testing.assert_allclose(point_kinematics(r) @ q, t + np.cross(th, r), rtol=1e-14)
        np.testing.assert_allclose(skew(r) @ th, np.cross(r, th), rtol=1e-14)


@pytest.mark.parametrize("dof", ["x", "y", "z", "rx", "ry", "rz"])
def test_ground_motion_at_dc_moves_the_stack_rigidly(dof):
    """Every ground spring sees the ground's 6-DOF motion at its own point: at DC the
    whole stack follows the ground rigidly about the reference point."""
    st = example("40m-cubes")
    from dataclasses import replace
    ref = (0.01, -0.02, 0.03)
    st = replace(st, ground_reference=ref, excitations=(GroundMotion("g", dof),), tfs=())
    asm = assemble(st)
    X = solve_dofs(asm, [1e-7])[0][:, 0]
    g = np.zeros(6)
    g["x y z rx ry rz".split().index(dof)] = 1.0
    for i, b in enumerate(st.bodies):
        expected = np.concatenate([point_kinematics(np.subtract(b.cm, ref)) @ g, g[3:]])
        np.testing.assert_allclose(X[6 * i:6 * i + 6].real, expected, atol=1e-6)


@pytest.mark.parametrize("name", ["single-stage-viton", "40m-cubes", "40m-cars", "mit-stack-a"])
def test_residual_of_the_solve(name):
    asm = assemble(example(name))
    X = solve_dofs(asm, F)
    assert residual(asm, F, X).max() < 1e-13


@pytest.mark.parametrize("name", ["40m-cubes", "mit-stack-a", "single-stage-viton"])
def test_unit_dc_transmissibility_in_the_driven_dof(name):
    st = example(name)
    frf = frequency_response(st, [1e-5])
    checked = 0
    for s in st.sensors:
        if s.kind == "point" and s.body == st.bodies[-1].name:
            axis = "xyz"[int(np.argmax(np.abs(s.direction)))]
            if f"{axis}_g" in frf.inputs and s.point == st.bodies[-1].cm:
                assert frf.tf(f"{s.name}/{axis}_g")[0] == pytest.approx(1.0, abs=1e-6)
                checked += 1
    assert checked >= 2


def test_reciprocity_of_collocated_receptances():
    """Forces and sensors at the same points: the receptance matrix is symmetric
    (Z is complex symmetric, also with complex table stiffness)."""
    st = example("single-stage-viton")
    pts = [(0.5, 0.4, 0.2159), (-0.3, 0.1, 0.0), (0.1, -0.4, 0.1)]
    dirs = [(1, 0, 0), (0.3, 0.4, 0.8), (0, 1, 0)]
    from dataclasses import replace
    exc = tuple(PointLoad(f"f{i}", "table", p, d) for i, (p, d) in enumerate(zip(pts, dirs)))
    sen = tuple(Sensor(f"u{i}", "table", "point", p, d) for i, (p, d) in enumerate(zip(pts, dirs)))
    st = replace(st, excitations=exc, sensors=sen, tfs=())
    H = frequency_response(st, F).values
    scale = np.abs(H).max(axis=(1, 2))[:, None, None]
    assert np.abs(H - H.transpose(0, 2, 1)).max() / 1 < 1e-12 * scale.max()
    np.testing.assert_allclose(H, H.transpose(0, 2, 1), rtol=1e-10, atol=1e-14 * scale.max())


def _chain(n_bodies, model=None):
    bodies, springs = [], []
    lower = "ground"
    for i in range(n_bodies):
        b = box_body(f"b{i}", 5.0 + i % 3, (0.01 * i, 0, 0.2 * i + 0.1))
        bodies.append(b)
        springs += four_springs(f"s{i}_", lower, b.name, 0.2 * i, 2e3, 2.5e3, 1e4, cx=3.0, cz=5.0)
        if model is not None:
            springs[-1] = Spring(springs[-1].name, lower, b.name, springs[-1].point_a, springs[-1].point_b,
                                 (Axis(model), Axis(model), Axis(model)))
        lower = b.name
    exc = (GroundMotion("x_g", "x"), GroundMotion("z_g", "z"), PointLoad("f", "b0", (0, 0, 0.1), (1, 1, 0)))
    sen = (Sensor.dof("z_top", bodies[-1], "z"), Sensor.dof("x_top", bodies[-1], "x"))
    return Stack("chain", tuple(bodies), tuple(springs), exc, sen)


def test_banded_solve_equals_the_dense_solve():
    st = _chain(30, FourPole(1e4, 3e4, 40.0))
    f = np.logspace(-1, 2.5, 60)
    asm = assemble(st)
    Xd = solve_dofs(asm, f, "dense")
    for method in ("banded",):
        Xb = solve_dofs(asm, f, method)
        np.testing.assert_allclose(Xb, Xd, rtol=1e-9, atol=1e-12 * np.abs(Xd).max())
        assert residual(asm, f, Xb).max() < 1e-12
    from ssstack.frequency.solve import choose_method
    assert choose_method(asm) == "banded"


def test_several_stacks_solved_together_equal_each_solve_alone():
    """One direct solve: the batched solve of a sweep's variants (dense systems of one size
    stacked into one LAPACK call) gives each stack's frequency_response bit for bit, also
    when the batch mixes sizes and banded systems."""
    from ssstack.frequency.solve import frequency_responses
    stacks = [example("40m-cubes"), example("40m-cars"), sdof_stack(), _chain(30, FourPole(1e4, 3e4, 40.0)),
              example("40m-cubes")]
    f = np.geomspace(0.5, 200, 90)
    for frf, st in zip(frequency_responses(stacks, f), stacks):
        alone = frequency_response(st, f)
        assert frf.title == alone.title and frf.outputs == alone.outputs and frf.inputs == alone.inputs
        assert np.array_equal(frf.values, alone.values)
        assert frf.output_units == alone.output_units and frf.input_units == alone.input_units


def test_the_peak_of_a_direct_solve_is_refined_between_grid_points():
    from ssstack.frequency.peaks import peak_gain, sigma_max
    st = example("40m-cubes")
    coarse = np.geomspace(1, 100, 40)
    pk = peak_gain(st, coarse, ["z_g"], ["x_cm"])
    fine = np.geomspace(pk.x * 0.99, pk.x * 1.01, 2001)
    best = sigma_max(frequency_response(st, fine), ["z_g"], ["x_cm"]).max()
    grid = sigma_max(frequency_response(st, coarse), ["z_g"], ["x_cm"]).max()
    assert pk.value >= grid and pk.value == pytest.approx(best, rel=1e-6)


def test_identical_models_are_grouped_so_the_frequency_loop_stays_small():
    st = _chain(10, FourPole(1e4, 3e4, 40.0))
    asm = assemble(st)
    assert len(asm.models) == 1


def test_bad_frequencies_are_rejected():
    with pytest.raises(ValueError, match="finite and >= 0"):
        frequency_response(sdof_stack(), [1.0, float("nan")])


def test_frf_csv_round_trip(tmp_path):
    st = example("single-stage-viton")
    frf = frequency_response(st, F[:50])
    p = tmp_path / "a.csv"
    frf.to_csv(p)
    assert p.read_text().splitlines()[0] == "tf,freq_hz,re,im"
    from ssstack import FRF
    back = FRF.from_csv(p)
    for name in ("Rxx", "Ryy", "Rzz"):
        np.testing.assert_array_equal(back.tf(name), frf.tf(name))


def test_every_example_solves(tmp_path):
    for name in example_names():
        frf = frequency_response(example(name), [1.0, 10.0])
        assert np.all(np.isfinite(frf.values))


def test_rotated_spring_frame_swaps_axes():
    """A spring whose local x axis is global y carries its kx along y."""
    st = example("single-stage-viton")
    from dataclasses import replace
    rot = ((0.0, 1.0, 0.0), (-1.0, 0.0, 0.0), (0.0, 0.0, 1.0))   # local x = +y, local y = -x
    swapped = tuple(replace(s, axes=(Axis(Constant(1e5)), Axis(Constant(3e5)), s.axes[2])) for s in st.springs)
    rotated = tuple(replace(s, axes=(Axis(Constant(3e5)), Axis(Constant(1e5)), s.axes[2]), frame=rot)
                    for s in st.springs)
    a = frequency_response(replace(st, springs=swapped), F).values
    b = frequency_response(replace(st, springs=rotated), F).values
    np.testing.assert_allclose(b, a, rtol=1e-12, atol=1e-14 * np.abs(a).max())


def test_velocity_sensor_and_moment_excitation():
    st = sdof_stack()
    from dataclasses import replace
    body = st.bodies[0]
    st = replace(st, excitations=st.excitations + (PointLoad("mz", "mass", (0, 0, 0), (0, 0, 1), "moment"),),
                 sensors=st.sensors + (Sensor.dof("v_z", body, "z", "velocity"), Sensor.dof("rz", body, "rz")))
    frf = frequency_response(st, F)
    np.testing.assert_allclose(frf.tf("v_z/fz"), 2j * np.pi * F * frf.tf("z/fz"), rtol=1e-13)
    # yaw: 4 springs of kx/4, ky/4 at radius r: K_rz = (kx/4 + ky/4) * sum(r^2)... closed form
    k_t = 3e3 / 4
    K_rz = 4 * k_t * (0.2 ** 2 + 0.15 ** 2)
    Izz = body.inertia[2][2]
    w = 2 * np.pi * F
    np.testing.assert_allclose(frf.tf("rz/mz"), 1 / (K_rz - w * w * Izz), rtol=1e-11)
    assert frf.units("rz/mz") == "rad/(N m)" and frf.units("v_z/fz") == "(m/s)/N"
    assert frf.units("z/z_g") == "m/m"


@pytest.mark.parametrize("n", [9, 30])
def test_sum_of_diagonal_sparse_and_dense_terms_equals_the_explicit_solve(n):
    """``solve_sum`` builds Z from its terms by kind (diagonal terms on the diagonal, zero terms dropped,
    the others on their pattern); against LAPACK on the explicitly summed Z (below and above
    FACTOR_ONCE_N, i.e. the batched and the factor-once paths), and the refined solution's residual."""
    from reduction.linsolve import solve_sum

    rng = np.random.default_rng(n)
    nf, m = 40, 3
    A = rng.standard_normal((n, n))
    sparse = np.zeros((n, n))
    sparse[0, 1] = sparse[1, 0] = 2.0
    mats = [np.diag(rng.uniform(1, 2, n)), np.zeros((n, n)), A + A.T, np.diag(rng.standard_normal(n)) * 1j,
            sparse]
    coeffs = rng.standard_normal((len(mats), nf)) + 1j * rng.standard_normal((len(mats), nf))
    coeffs[2] *= 0.1                                   # keep Z diagonally heavy: well conditioned
    R = rng.standard_normal((n, m)) + 0j
    Z = np.einsum("jk,jab->kab", coeffs, np.array(mats, dtype=complex))
    X = solve_sum(mats, coeffs, R, "dense")
    ref = np.linalg.solve(Z, np.broadcast_to(R, (nf, n, m)))
    assert np.max(np.abs(X - ref)) <= 1e-12 * np.max(np.abs(ref))
    res = np.linalg.norm(Z @ X - R, axis=(1, 2)) / (np.linalg.norm(Z, axis=(1, 2)) * np.linalg.norm(X, axis=(1, 2)))
    assert np.all(res < 1e-14)
