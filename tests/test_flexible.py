"""Flexible bodies: the solid FE against closed forms, and the flexible stack against the rigid one,
its realization and physics (reciprocity, DC unity)."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from solids import Block, free_modes
from solids.reference import (FREE_SQUARE_PLATE, cowper_shear_factor_rectangle, plate_frequency,
                              timoshenko_free_free, torsion_free_free)
from ssstack import example, frequency_response
from ssstack.app.cli import main
from ssstack.io.stackfile import stack_from_dict
from ssstack.model.flexibility import Flexibility

STEEL = dict(E=200e9, nu=0.3, rho=7850.0)


def _bar_modes(L=1.0, a=0.05):
    return free_modes([Block((0, 0, 0), (L, a, a), STEEL["rho"])], STEEL["E"], STEEL["nu"], 3000.0)


def test_free_free_bar_bending_and_torsion_against_timoshenko_and_saint_venant():
    L, a = 1.0, 0.05
    fm = _bar_modes(L, a)
    E, nu, rho = STEEL["E"], STEEL["nu"], STEEL["rho"]
    G = E / (2 * (1 + nu))
    f_b = timoshenko_free_free(E, G, cowper_shear_factor_rectangle(nu), rho, a * a, a ** 4 / 12, L)
    f_t = torsion_free_free(G, rho, a, a, L)
    f = fm.frequency_hz
    assert abs(f[0] / f_b - 1) < 0.02 and abs(f[1] / f_b - 1) < 0.02       # bending in y and z
    assert np.min(np.abs(f / f_t - 1)) < 0.02                               # torsion
    assert fm.rigid_residual < 1e-8                                          # six rigid modes to round-off


def test_mass_normalised_modes_orthogonal_to_the_rigid_fields():
    from solids.modes import rigid_fields

    fm = _bar_modes()
    R = rigid_fields(fm.basis.doflocs, fm.cm - np.asarray(fm.offset))
    assert np.allclose(fm.shapes.T @ (fm.M @ fm.shapes), np.eye(fm.shapes.shape[1]), atol=1e-9)
    assert np.abs(R.T @ (fm.M @ fm.shapes)).max() < 1e-9 * np.sqrt(np.abs(fm.rigid_mass).max())
    assert np.allclose(fm.rigid_mass[:3, :3], 19.625 * np.eye(3), rtol=1e-12)  # 7850 kg/m^3 x 1 x 0.05 x 0.05


def test_tensor_product_assembly_equals_scikit_fem():
    from solids.mesh import block_mesh
    from solids.modes import matrices, skfem_matrices

    mesh, rho = block_mesh([Block((0, 0, 0), (1, .05, .07), 7850.0), Block((0, .05, 0), (.2, .1, .07), 2000.0)], 0.1)
    _, K, M = matrices(mesh, rho, 200e9, 0.3)
    K2, M2 = skfem_matrices(mesh, rho, 200e9, 0.3)
    assert abs(K - K2).max() < 1e-12 * abs(K2).max() and abs(M - M2).max() < 1e-12 * abs(M2).max()


def test_free_square_plate_against_leissa():
    # a / h = 40 (Kirchhoff); Leissa 1969, Table 4.85: 13.468, 19.596, 24.270 for nu = 0.3
    a, h = 1.0, 0.025
    fm = free_modes([Block((0, 0, 0), (a, a, h), 2700.0)], 70e9, 0.3, 1.1 * plate_frequency(24.27, 70e9, 0.3, 2700, h, a),
                    divisions=1)
    ref = [plate_frequency(p, 70e9, 0.3, 2700.0, h, a) for p in FREE_SQUARE_PLATE[:3]]
    assert np.allclose(fm.frequency_hz[:3], ref, rtol=0.02)


def test_mesh_convergence_is_monotone_from_above():
    L, a = 1.0, 0.05
    fs = [free_modes([Block((0, 0, 0), (L, a, a), 7850.0)], 200e9, 0.3, 400.0, size=L / n, divisions=1).frequency_hz[0]
          for n in (4, 8, 16)]
    assert fs[0] > fs[1] > fs[2]                        # a conforming displacement FE is stiff
    assert abs(fs[2] - fs[1]) < 0.25 * abs(fs[1] - fs[0])


BAR_STACK = """
[stack]
name = "steel-bar"
[spring_type.soft]
kx = "1 N/m"
ky = "1 N/m"
kz = "1 N/m"
[[body]]
name = "bar"
density = "7850 kg/m^3"
shape = { type = "box", size = "[1, 0.05, 0.05] m", center = "[0, 0, 0.5] m" }
flexible = { E = "200 GPa", nu = 0.3, damping_ratio = 0.01, fmax = "1 kHz" }
"""


def _bar_stack(tmp_path):
    text = BAR_STACK + "".join(
        f'[[spring]]\nname = "s{i}"\ntype = "soft"\nbetween = ["ground", "bar"]\nat = "[{x}, {y}, 0.475] m"\n'
        for i, (x, y) in enumerate([(-0.4, -0.02), (0.4, -0.02), (0.4, 0.02), (-0.4, 0.02)]))
    p = tmp_path / "bar.toml"
    p.write_text(text)
    return p


def test_body_modes_of_a_free_free_steel_bar_match_timoshenko(tmp_path, capsys):
    p = _bar_stack(tmp_path)
    assert main(["body-modes", str(p), "bar", "--json", "-"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["body"] == "bar"
    f = [m["frequency_hz"] for m in out["modes"]]
    assert f == sorted(f) and f[0] > 1.0                      # rigid-body modes left out
    E, nu, rho, a = 200e9, 0.3, 7850.0, 0.05
    f_b = timoshenko_free_free(E, E / 2.6, cowper_shear_factor_rectangle(nu), rho, a * a, a ** 4 / 12, 1.0)
    assert abs(f[0] / f_b - 1) < 0.02
    assert all(len(m["effective_mass_kg"]) == 3 and m["label"] for m in out["modes"])
    assert main(["body-modes", str(p), "bar", "--plot", "1", "--out", str(tmp_path / "pics")]) == 0
    assert (tmp_path / "pics" / "bar-mode-01.png").stat().st_size > 1000


def _coarse(stack, stiffer: float = 1.0):
    """The stack with every flexible body on a coarse mesh (fast tests), E times ``stiffer`` (and fmax times
    its square root, so the same modes are kept, each sqrt(stiffer) times higher)."""
    bodies = tuple(replace(b, flexible=replace(b.flexible, mesh_size=0.0254 * 2.75, mesh_divisions=1,
                                               E=b.flexible.E * stiffer, fmax=b.flexible.fmax * np.sqrt(stiffer)))
                   if b.flexible is not None else b for b in stack.bodies)
    return replace(stack, bodies=bodies)


@pytest.fixture(scope="module")
def flexible_40m():
    return _coarse(example("40m-cubes-flexible"))


def test_rigid_limit_recovers_the_rigid_stack(flexible_40m):
    rigid = example("40m-cubes")
    stiff = _coarse(example("40m-cubes-flexible"), stiffer=1e8)          # E -> oo: modes kept, 1e4 x higher
    assert all(b.n_modes > 0 for b in stiff.bodies)
    f = np.logspace(0, 3, 60)
    a, b = frequency_response(stiff, f), frequency_response(rigid, f)
    for t in rigid.tfs:
        ya, yb = a.tf(t.name), b.tf(t.name)
        peak = np.abs(yb).max()
        if peak > 0:
            assert np.abs(ya - yb).max() < 1e-6 * peak, t.name


def test_flexible_stack_reciprocity_and_dc_unity(flexible_40m):
    from ssstack.frequency.assembly import assemble

    asm = assemble(flexible_40m)
    Z = asm.dynamic_stiffness([77.0])[0]
    assert np.allclose(Z, Z.T, rtol=0, atol=1e-12 * np.abs(Z).max())       # reciprocity: Z symmetric
    frf = frequency_response(flexible_40m, [1e-3])
    for t in ("x_cm/x_g", "z_cm/z_g"):
        assert abs(frf.tf(t)[0] - 1) < 1e-5


def test_flexible_stack_shows_horseshoe_modes_in_its_tfs(flexible_40m):
    from ssstack.frequency.modes import modes

    m = modes(flexible_40m)
    internal = [f for f, lab in zip(m.frequency_hz, m.labels) if "internal" in lab]
    assert internal and min(internal) > 30.0


def test_realization_of_the_flexible_stack_agrees_with_the_direct_solve(flexible_40m):
    from ssstack.statespace.realization import realize, state_space_frf

    sys_ = realize(flexible_40m, strict=True)
    f = np.logspace(0, np.log10(2000), 200)
    d = frequency_response(flexible_40m, f)
    s = state_space_frf(sys_, f)
    largest = np.abs(d.values).max()
    for t in flexible_40m.tfs:          # y_cm/z_g vanishes by symmetry: its peak is round-off of the largest
        i, j = d.outputs.index(t.sensor), d.inputs.index(t.excitation)
        peak = max(np.abs(d.values[:, i, j]).max(), 1e-6 * largest)
        assert np.abs(s.values[:, i, j] - d.values[:, i, j]).max() <= 1e-9 * peak, t.name


def test_loss_factor_bodies_are_refused_by_the_exact_realization(flexible_40m):
    from ssstack.statespace.realization import NotRealizableError, realize

    lossy = replace(flexible_40m, bodies=tuple(
        replace(b, flexible=replace(b.flexible, damping_ratio=0.0, eta=0.02)) for b in flexible_40m.bodies))
    with pytest.raises(NotRealizableError, match="flexible.eta"):
        realize(lossy, fit=False)


def test_reduced_body_against_the_unreduced_fe_below_cutoff():
    import scipy.sparse.linalg as spla

    fm = _bar_modes()
    pts = np.array([[0.0, 0.025, 0.05], [1.0, 0.0, 0.025]])             # drive one end in z, read the other
    P = fm.interpolation(pts)                                           # rows x(p), y(p), z(p)
    drive, read = P.getrow(4).toarray().ravel(), P.getrow(5).toarray().ravel()
    from solids.modes import rigid_fields

    R = rigid_fields(fm.basis.doflocs, fm.cm - np.asarray(fm.offset))
    Mr_inv = np.linalg.inv(fm.rigid_mass)
    for f in (100.0, 500.0, 900.0):
        w2 = (2 * np.pi * f) ** 2
        full = read @ spla.spsolve((fm.stiffness_matrix() - w2 * fm.M).tocsc(), drive)
        rigid = -(read @ R) @ Mr_inv @ (R.T @ drive) / w2
        elastic = np.sum((read @ fm.shapes) * (drive @ fm.shapes) / (4 * np.pi ** 2 * fm.frequency_hz ** 2 - w2))
        assert abs(rigid + elastic - full) < 0.05 * abs(full), f     # truncated modes: no residual flexibility


def test_flexible_table_errors_name_the_key():
    from ssstack.model.errors import StackError

    data = {"stack": {"name": "x"}, "body": [{"name": "b", "mass": 1.0, "cm": [0, 0, 0], "inertia": [1, 1, 1],
                                              "flexible": {"E": "1 GPa", "nu": 0.3}}]}
    with pytest.raises(StackError, match="flexible"):
        stack_from_dict(data)
    with pytest.raises(StackError, match="nu"):
        Flexibility(E=1e9, nu=0.7)
    with pytest.raises(StackError, match="not both"):
        Flexibility(E=1e9, nu=0.3, damping_ratio=0.01, eta=0.02)


@pytest.mark.slow
def test_bundled_flexible_example_frf_and_ss_agree_and_rigid_limit():
    """Done-when, on the bundled example's default meshes (about a minute of finite elements)."""
    from ssstack.statespace.realization import realize, state_space_frf

    st = example("40m-cubes-flexible")
    sys_ = realize(st, strict=True)
    f = np.logspace(-1, 3, 500)
    d = frequency_response(st, f)
    s = state_space_frf(sys_, f)
    largest = np.abs(d.values).max()
    for t in st.tfs:
        i, j = d.outputs.index(t.sensor), d.inputs.index(t.excitation)
        peak = max(np.abs(d.values[:, i, j]).max(), 1e-6 * largest)
        assert np.abs(s.values[:, i, j] - d.values[:, i, j]).max() <= 1e-9 * peak, t.name
    stiff = replace(st, bodies=tuple(replace(b, flexible=replace(b.flexible, E=b.flexible.E * 1e8, fmax=1.0))
                                     for b in st.bodies))                # E -> oo: every mode above fmax
    assert all(b.n_modes == 0 for b in stiff.bodies)
    a, b = frequency_response(stiff, f), frequency_response(example("40m-cubes"), f)
    for t in st.tfs:
        assert np.abs(a.tf(t.name) - b.tf(t.name)).max() <= 1e-6 * max(np.abs(b.tf(t.name)).max(), 1e-300), t.name


def test_diagnosis_names_the_nearest_predicted_body_mode(flexible_40m):
    from types import SimpleNamespace

    from ssstack.app.diagnosis_output import body_mode_links
    from ssstack.model.extensions import InternalResonance

    eff = InternalResonance("horseshoe1", 66.0, 0.01, 0.5, "y", (0.0, 0.127, 0.035))
    finding = SimpleNamespace(cause="internal_resonance", effect=eff, parameters=eff.parameters())
    links = body_mode_links(flexible_40m, [finding])
    fm = flexible_40m.body("horseshoe1").free_modes().frequency_hz
    assert links[0]["free_mode"]["frequency_hz"] == pytest.approx(fm[np.argmin(abs(fm - 66.0))])
    assert links[0]["free_mode"]["effective_mass_kg"] > 0
    assert "horseshoe1 internal" in links[0]["in_stack_mode"]["label"]
    rigid = body_mode_links(example("40m-cubes"), [finding])
    assert "rigid" in rigid[0]["note"]


def test_sweep_metrics_of_flexible_bodies(flexible_40m):
    from ssstack.studies.flexible_metrics import body_mode, rigid_counterpart, rigid_ratio

    f1 = body_mode(flexible_40m, {"name": "f1", "body": "horseshoe1"}, None, {})
    assert f1 == flexible_40m.body("horseshoe1").free_modes().frequency_hz[0]
    assert rigid_counterpart(flexible_40m).n_dofs == 18
    low = rigid_ratio(flexible_40m, {"name": "r", "tf": "x_cm/x_g", "at_hz": 0.5}, None, {})
    assert abs(low - 1) < 1e-3                      # far below the internal modes the bodies are rigid


def test_internal_resonance_on_a_flexible_body_keeps_it_flexible(flexible_40m, tmp_path):
    """The extension's mode hangs on the elastic body: both coexist, the total mass is kept, the extended
    stack shows a mode at the extension's own frequency (a closed form: the modal mass on its spring, far
    from the body modes, moves at sqrt(k / m_i) to within the coupling) and round-trips through a stack file."""
    from ssstack.frequency.modes import modes
    from ssstack.io.stackfile import read_stack, write_stack
    from ssstack.model.extensions import InternalResonance

    base = flexible_40m.body("horseshoe1")
    eff = InternalResonance("horseshoe1", 333.0, 0.01, 0.05, "z", (0.0, 0.127, 0.035))
    ext = eff.apply(flexible_40m)
    hs = ext.body("horseshoe1")
    assert hs.flexible == base.flexible and hs.n_modes == base.n_modes
    total = sum(b.mass for b in ext.bodies)
    assert total == pytest.approx(sum(b.mass for b in flexible_40m.bodies), rel=1e-12)
    assert ext.n_dofs == flexible_40m.n_dofs + 6
    f = modes(ext).frequency_hz
    assert np.min(np.abs(f - 333.0)) < 0.05 * 333.0
    path = tmp_path / "ext.toml"
    write_stack(ext, path)
    back = read_stack(path)
    assert back.body("horseshoe1").flexible is not None and back.n_dofs == ext.n_dofs
    assert np.allclose(frequency_response(back, [50.0, 333.0]).values, frequency_response(ext, [50.0, 333.0]).values)
    from ssstack.model.errors import SsstackError
    from ssstack.model.extensions import CmOffset

    with pytest.raises(SsstackError, match="cm_offset of 'horseshoe1': a flexible body's CM"):
        CmOffset("horseshoe1", (0.001, 0.0, 0.0)).apply(flexible_40m)
    from ssstack.diagnosis import synthetic as syn

    truth = syn.rattler(flexible_40m, "horseshoe1", 333.0, 0.01, 0.05, "z", (0.0, 0.127, 0.035))
    assert truth.body("horseshoe1").flexible == base.flexible and truth.n_dofs == ext.n_dofs


def _stiffer_horseshoe(stack, factor):
    from ssstack.diagnosis.flexible_refit import with_material

    d = stack.body("horseshoe1").flexible.damping_ratio
    return with_material(stack, "horseshoe1", factor, d)


def test_flexible_refit_recovers_the_modulus_in_place_of_an_internal_resonance(flexible_40m):
    """Data of the stack (horseshoe1 its one flexible body) with horseshoe1 40 % stiffer: an internal
    resonance at its shifted second free mode explains part of it; the refitted flexible horseshoe
    recovers E x 1.4 (the truth) and beats the resonance on the held-out frequencies."""
    from ssstack.diagnosis import synthetic as syn
    from ssstack.diagnosis.diagnose import Finding, problem_for
    from ssstack.diagnosis.flexible_refit import flexible_refits
    from ssstack.diagnosis.problem import residuals, solve_predict, stack_for
    from ssstack.diagnosis.selection import error_db
    from ssstack.model.extensions import InternalResonance

    one = replace(flexible_40m, bodies=tuple(b if b.name == "horseshoe1" else replace(b, flexible=None)
                                             for b in flexible_40m.bodies))   # one body to refit: fast
    truth = _stiffer_horseshoe(one, 1.4)
    data = syn.measure(truth, ["x_cm/x_g", "z_cm/z_g"], np.geomspace(5, 1000, 150), noise=0.01, rng=3)
    prob = problem_for(one, data)
    f1 = truth.body("horseshoe1").free_modes().frequency_hz[1]
    eff = InternalResonance("horseshoe1", float(f1), 0.01, 0.3, "z", (0.0, 0.127, 0.035))
    err = error_db(residuals(prob, solve_predict(prob, stack_for(one, [eff])), "held"))
    finding = Finding("internal_resonance", eff, eff.parameters(), {}, (), (f1, f1), 0.0, {}, err, err)
    (r,) = flexible_refits(prob, one, [finding], err)
    assert r.body == r.finding_body == "horseshoe1"
    assert r.E_scale == pytest.approx(1.4, rel=0.02)
    assert r.gain_db > 0 and r.error_flexible_db < 0.5 * err
    assert r.stack.body("horseshoe1").flexible.E == pytest.approx(1.4 * one.body("horseshoe1").flexible.E, rel=0.02)
    rigid = example("40m-cubes")
    (note,) = flexible_refits(problem_for(rigid, data), rigid, [finding], err)
    assert note.stack is None and "rigid" in note.note


def _flexible_diagnose_case(tmp_path, n_freq):
    from ssstack.diagnosis import synthetic as syn
    from ssstack.io.stackfile import write_stack

    st = _coarse(example("40m-cubes-flexible"))
    data = syn.measure(_stiffer_horseshoe(st, 1.4), ["z_cm/z_g", "x_cm/x_g"], np.geomspace(5, 1000, n_freq),
                       noise=0.01, rng=3)
    write_stack(st, tmp_path / "st.toml")
    data.to_csv(tmp_path / "data.csv")
    return [str(tmp_path / "st.toml"), str(tmp_path / "data.csv"), "--out", str(tmp_path / "out"),
            "--json", str(tmp_path / "d.json")]


def test_diagnose_flexible_flag_writes_its_key(tmp_path):
    """The wiring, fast: no finding, so an empty list of refits (the refit itself: the test above)."""
    assert main(["diagnose", *_flexible_diagnose_case(tmp_path, 40), "--flexible", "--max-findings", "0"]) == 0
    assert json.loads((tmp_path / "d.json").read_text())["flexible_refits"] == []


@pytest.mark.slow
def test_diagnose_flexible_end_to_end(tmp_path):
    """``ssstack diagnose --flexible`` on data of a 40 % stiffer horseshoe1 (about 2 minutes): whatever the
    internal resonance the diagnosis fits, the refitted flexible model recovers E x 1.4, beats it on the
    held-out data, and its extended stack file loads and reproduces the refit."""
    from ssstack.io.stackfile import read_stack

    assert main(["diagnose", *_flexible_diagnose_case(tmp_path, 100), "--flexible", "--max-findings", "1"]) == 0
    refits = json.loads((tmp_path / "d.json").read_text())["flexible_refits"]
    assert refits, "expected an internal_resonance finding"
    best = max(refits, key=lambda r: r["gain_db"])
    assert best["body"] == "horseshoe1" and best["E_scale"] == pytest.approx(1.4, rel=0.02)
    assert best["gain_db"] > 0 and best["gain_db"] == pytest.approx(best["error_resonance_db"]
                                                                    - best["error_flexible_db"])
    assert read_stack(best["extended_stack"]).body("horseshoe1").flexible.E == pytest.approx(best["E_pa"])
