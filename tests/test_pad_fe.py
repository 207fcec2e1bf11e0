"""Pad stiffness by finite elements (elastomers.pad_fe)."""

import json
import subprocess
import sys

import numpy as np
import pytest

from elastomers.pad_fe import (PadError, PadGeometry, axisymmetric_per_modulus, calibrate_modulus, coarse_brick_axial,
                               pad_stiffness, shape_factor_compression_modulus, solid3d_per_modulus)

IN = 0.0254
LBF_IN = 4.4482216152605 / 0.0254
CONE = PadGeometry("cone", height=2 * IN, d_bottom=1.68 * IN, d_top=1.176 * IN)   # the assumed seed cone


def test_mesh_convergence_of_the_mixed_model_even_at_nu_0_4999():
    """No locking: the stiffness converges at the same rate at nu = 0.4999 as at 0.3."""
    for nu in (0.3, 0.4999):
        a = [axisymmetric_per_modulus(CONE, nu, 0, n) for n in (8, 16, 32)]
        s = [axisymmetric_per_modulus(CONE, nu, 1, n) for n in (8, 16, 32)]
        assert abs(a[1] / a[2] - 1) < 1e-3 and abs(s[1] / s[2] - 1) < 2e-3
        assert abs(a[0] - a[1]) > 2 * abs(a[1] - a[2])       # converging


def test_incompressible_limit_is_allowed_and_continuous():
    k5 = axisymmetric_per_modulus(CONE, 0.5, 0, 16)
    k4999 = axisymmetric_per_modulus(CONE, 0.4999, 0, 16)
    assert np.isfinite(k5) and abs(k4999 / k5 - 1) < 1e-3


def test_axisymmetric_harmonics_agree_with_the_3d_model():
    """Harmonic 0 (axial) and 1 (shear) on the meridian plane against the 3D quarter model."""
    g = PadGeometry("cylinder", height=0.05, d_bottom=0.1)
    for nu in (0.3, 0.4999):
        assert solid3d_per_modulus(g, nu, "axial", 4) == pytest.approx(axisymmetric_per_modulus(g, nu, 0, 32), rel=1e-2)
        assert solid3d_per_modulus(g, nu, "shear", 4) == pytest.approx(axisymmetric_per_modulus(g, nu, 1, 32), rel=1e-2)


def test_slender_column_limits():
    """h/d = 6: axial -> E A / h; shear -> a guided Timoshenko beam, 1/k = h/(kappa G A) + h^3/(12 E I)."""
    d, h, E, nu = 0.02, 0.12, 1.0, 0.3
    g = PadGeometry("cylinder", height=h, d_bottom=d)
    A, I, G = np.pi * d * d / 4, np.pi * d ** 4 / 64, E / (2 * (1 + nu))
    assert axisymmetric_per_modulus(g, nu, 0, 48) == pytest.approx(E * A / h, rel=0.02)
    kappa = 6 * (1 + nu) / (7 + 6 * nu)
    beam = 1 / (h / (kappa * G * A) + h ** 3 / (12 * E * I))
    assert axisymmetric_per_modulus(g, nu, 1, 48) == pytest.approx(beam, rel=0.03)


@pytest.mark.parametrize("S", [0.5, 1.0, 2.0])
def test_thin_bonded_disc_against_the_shape_factor_formula(S):
    """E_c = E (1 + 2 S^2) for incompressible bonded discs (Gent and Lindley), S >= 0.5."""
    d = 0.1
    g = PadGeometry("cylinder", height=d / (4 * S), d_bottom=d)
    assert g.shape_factor() == pytest.approx(S)
    Ec = axisymmetric_per_modulus(g, 0.5, 0, 32) * g.height / g.loaded_area()
    assert Ec == pytest.approx(shape_factor_compression_modulus(1.0, 0.5, S), rel=0.05)


def test_compressibility_matters_for_very_thin_discs():
    """S = 5: with nu = 0.499 the bulk modulus caps E_c (1/E_c' = 1/E_c + 1/K)."""
    d, S = 0.1, 5.0
    g = PadGeometry("cylinder", height=d / (4 * S), d_bottom=d)
    Ec = axisymmetric_per_modulus(g, 0.499, 0, 32) * g.height / g.loaded_area()
    Ec_inc = axisymmetric_per_modulus(g, 0.5, 0, 32) * g.height / g.loaded_area()
    corrected = shape_factor_compression_modulus(1.0, 0.499, S)
    assert Ec < 0.85 * Ec_inc
    assert Ec == pytest.approx(corrected, rel=0.1)


def test_coarse_bricks_lock_and_the_fine_model_does_not():
    """The seed's 2-brick model: stiffer as nu -> 0.5 (volumetric locking) against the fine cone."""
    side = np.sqrt(np.pi) / 2           # square of equal area
    f = []
    for nu in (0.3, 0.49, 0.499):
        f.append(coarse_brick_axial(CONE.d_bottom * side, CONE.d_top * side, CONE.height, 1.0, nu)
                 / axisymmetric_per_modulus(CONE, nu, 0, 24))
    assert f[0] < 1.05 and f[1] > 1.2 and f[2] > f[1]
    # more pure-displacement elements lock less
    k8 = coarse_brick_axial(CONE.d_bottom * side, CONE.d_top * side, CONE.height, 1.0, 0.499, elements=8)
    assert k8 / axisymmetric_per_modulus(CONE, 0.499, 0, 24) < 1.1


def test_seed_calibration_reproduces_e_and_the_shear_stiffness():
    """Seed, section 2: the fine model calibrated to K_ax = 1709.1 lbf/in gives E = 13.59 MPa
    and K_sh = 284.9 lbf/in. With the assumed cone (1.68 -> 1.176 in, 2 in long):"""
    res = calibrate_modulus(CONE, 1709.1 * LBF_IN, 0.499, mesh=32)
    assert res.E == pytest.approx(13.59e6, rel=0.005)
    assert res.k_shear / LBF_IN == pytest.approx(284.9, rel=0.005)
    assert res.k_axial / LBF_IN == pytest.approx(1709.1, rel=1e-9)


def test_stiffness_is_linear_in_the_modulus():
    a, b = pad_stiffness(CONE, 1e6, 0.49, mesh=8), pad_stiffness(CONE, 3e6, 0.49, mesh=8)
    assert b.k_axial == pytest.approx(3 * a.k_axial, rel=1e-12)
    assert b.k_shear == pytest.approx(3 * a.k_shear, rel=1e-12)
    assert a.per_modulus_axial == pytest.approx(a.k_axial / 1e6)


def test_hole_lowers_the_stiffness_and_block_matches_its_symmetry():
    solid = axisymmetric_per_modulus(PadGeometry("cylinder", height=0.02, d_bottom=0.05), 0.49, 0, 16)
    holed = axisymmetric_per_modulus(PadGeometry("cylinder", height=0.02, d_bottom=0.05, hole=0.02), 0.49, 0, 16)
    assert holed < solid
    # a square block and the same block rotated (width <-> depth) give the same stiffness
    b1 = solid3d_per_modulus(PadGeometry("block", height=0.02, width=0.04, depth=0.03), 0.45, "axial", 3)
    b2 = solid3d_per_modulus(PadGeometry("block", height=0.02, width=0.03, depth=0.04), 0.45, "axial", 3)
    assert b1 == pytest.approx(b2, rel=2e-2)


@pytest.mark.parametrize("kwargs,msg", [
    (dict(shape="sphere", height=1.0), "expected one of"),
    (dict(shape="cone", height=1.0, d_bottom=1.0), "d_top must be a positive length"),
    (dict(shape="block", height=1.0, width=1.0, depth=1.0, hole=0.1), "central hole"),
    (dict(shape="cylinder", height=1.0, d_bottom=1.0, hole=2.0), "hole diameter"),
])
def test_bad_geometry_is_a_clear_error(kwargs, msg):
    with pytest.raises(PadError, match=msg):
        PadGeometry(**kwargs)


def test_pad_cli_json_contract():
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "pad", "--shape", "cylinder", "--diameter", "1.4 in",
                        "--height", "2 in", "--E", "13.59 MPa", "--nu", "0.499", "--json"],
                       capture_output=True, text=True, check=True)
    d = json.loads(r.stdout)
    assert set(d) >= {"k_axial", "k_shear"}
    assert d["k_axial"] == pytest.approx(1709.1 * LBF_IN, rel=0.01)
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "pad", "--shape", "cone", "--d-bottom", "0.04",
                        "--height", "0.05", "--E", "1e6", "--nu", "0.49"], capture_output=True, text=True)
    assert r.returncode == 2 and "needs --d-top" in r.stderr and "Traceback" not in r.stderr


def test_stack_file_pad_from_geometry(tmp_path):
    from ssstack.io.stackfile import StackFileError, read_stack
    text = """
[stack]
name = "pad-test"
[[body]]
name = "table"
mass = "100 kg"
cm = [0, 0, 0.1]
inertia = [[1, 0, 0], [0, 1, 0], [0, 0, 1]]
[[spring]]
name = "p1"
between = ["ground", "table"]
at = [0, 0, 0]
[spring.pad]
shape = "cone"
d_bottom = "1.68 in"
d_top = "1.176 in"
height = "2 in"
E = "13.59 MPa"
nu = 0.499
frequency_dependence = "viton-table1"
"""
    p = tmp_path / "s.toml"
    p.write_text(text)
    st = read_stack(p)
    ax = st.springs[0].axes
    ref = pad_stiffness(CONE, 13.59e6, 0.499)
    assert ax[2].stiffness.dc().real == pytest.approx(ref.k_axial, rel=1e-9)
    assert ax[0].stiffness.dc().real == pytest.approx(ref.k_shear, rel=1e-9)
    assert abs(ax[2].stiffness.at([10.0])[0].imag) > 0.4 * ref.k_axial        # VITON Table 1: k2 = 0.469
    p.write_text(text.replace('at = [0, 0, 0]', 'at = [0, 0, 0]\nkz = "1 N/m"'))
    with pytest.raises(StackFileError, match="give either a pad"):
        read_stack(p)
    p.write_text(text.replace('E = "13.59 MPa"', 'E = "13.59 kg"'))
    with pytest.raises(StackFileError, match=r"spring\[0\] 'p1'\.pad\.E: .*expected a pressure"):
        read_stack(p)


def test_frequency_dependent_pad_from_a_complex_modulus():
    """E(f) = 13.59 MPa (k1 + i k2) of VITON Table 1: the axial stiffness is the table scaled
    by the stiffness per unit modulus, at every frequency."""
    from elastomers.pad_fe import stiffness_models
    from elastomers.viton import viton_table
    ks, ka = stiffness_models(CONE, 0.499, viton_table(13.59e6), mesh=16)
    f = np.array([0.0, 1.0, 10.0, 100.0])
    unit = pad_stiffness(CONE, 1.0, 0.499, mesh=16)
    np.testing.assert_allclose(ka.at(f), viton_table(13.59e6 * unit.per_modulus_axial).at(f), rtol=1e-12)
    np.testing.assert_allclose(ks.at(f) / ka.at(f), unit.k_shear / unit.k_axial, rtol=1e-12)


@pytest.mark.parametrize("shape,dims,problem,flag_message", [
    ("cone", dict(height=1.0, d_bottom=1.0), "missing", "--shape cone needs --d-top"),
    ("block", dict(width=1.0, depth=1.0), "required", "--height is required"),
    ("cylinder", dict(height=1.0, diameter=1.0, d_bottom=1.0), "extra", "--shape cylinder does not take --d-bottom"),
    ("pyramid", dict(height=1.0, d_bottom=1.0, d_top=0.5, diameter=1.0), "extra",
     "--shape pyramid does not take --diameter"),
])
def test_one_rule_for_the_dimensions_of_each_pad_shape(shape, dims, problem, flag_message):
    """PadGeometry.from_dimensions is the check the CLI and the stack files share; each names
    the input its own way (a flag, a key)."""
    from elastomers.pad_fe import PadDimensionError
    with pytest.raises(PadDimensionError) as info:
        PadGeometry.from_dimensions(shape, **dims)
    assert info.value.problem == problem
    assert info.value.describe(lambda d: "--" + d.replace("_", "-")) == flag_message
    assert PadGeometry.from_dimensions("cylinder", height=0.02, diameter=0.05) == PadGeometry(
        "cylinder", height=0.02, d_bottom=0.05)


def test_stack_file_pad_dimensions_are_checked_before_any_solve(tmp_path):
    from ssstack.io.stackfile import StackFileError, stack_from_dict
    data = {"stack": {"name": "p"},
            "body": [{"name": "t", "mass": 1.0, "cm": [0, 0, 0], "inertia": [1, 1, 1]}],
            "spring": [{"name": "p1", "between": ["ground", "t"], "at": [0, 0, 0],
                        "pad": {"shape": "cone", "d_bottom": "1 in", "height": "2 in", "E": "1 MPa", "nu": 0.49}}]}
    with pytest.raises(StackFileError, match=r"spring\[0\] 'p1'\.pad\.d_top: shape cone needs d_top"):
        stack_from_dict(data, "f.toml")
    data["spring"][0]["pad"].update(d_top="1 in", width="1 in")
    with pytest.raises(StackFileError, match=r"spring\[0\] 'p1'\.pad\.width: shape cone does not take width"):
        stack_from_dict(data, "f.toml")
