"""Rational fits of stiffness: vector fitting, passivity, Maxwell fits, Kramers-Kronig,
and the realization of fitted springs."""

import json
import subprocess
import sys

import numpy as np
import pytest

from elastomers.fitting import fit_stiffness
from elastomers.kramers_kronig import implied_storage, kk_check
from elastomers.models import FourPole
from elastomers.passivity import check, crossings, enforce
from elastomers.rational import RationalStiffness
from elastomers.vectfit import vector_fit
from elastomers.viton import viton_table1
from ssstack import example, frequency_response, realize
from ssstack.statespace.fitted import fit_springs

F = np.logspace(-1, 3, 200)


def viton():
    f, k1, k2 = viton_table1()
    return np.array(f), np.array(k1) + 1j * np.array(k2)


def test_vector_fitting_recovers_a_known_rational_model():
    true = RationalStiffness(3.0, 0.0, (-2 * np.pi * 5 + 2j * np.pi * 40, -2 * np.pi * 5 - 2j * np.pi * 40,
                                        -2 * np.pi * 200, -2 * np.pi * 2), (50 + 30j, 50 - 30j, -800.0, -3.0))
    fit = vector_fit(F, true.at(F), 4)
    assert np.abs(fit.at(F) - true.at(F)).max() < 1e-10 * np.abs(true.at(F)).max()
    np.testing.assert_allclose(np.sort_complex(np.array(fit.poles)), np.sort_complex(np.array(true.poles)), rtol=1e-8)
    # with a viscous term too
    true2 = RationalStiffness(1.0, 0.01, (-30.0,), (-20.0,))
    fit2 = vector_fit(F, true2.at(F), 1, asymptote="de")
    assert fit2.e == pytest.approx(0.01, rel=1e-8) and fit2.d == pytest.approx(1.0, rel=1e-8)


def test_four_pole_is_a_passive_first_order_rational_model():
    fp = FourPole(2e5, 2.5e5, 75.0)
    fit = vector_fit(F, fp.at(F), 1)
    np.testing.assert_allclose(fit.at(F), fp.at(F), rtol=1e-10)
    assert fit.poles[0].real == pytest.approx(-fp.k2 / fp.c, rel=1e-9)
    assert check(fit).passive


def test_passivity_crossings_are_exact():
    """Im K of r/(s-p) pairs changes sign where the numerator polynomial has a root."""
    bad = RationalStiffness(1.0, 0.0, (-10 + 100j, -10 - 100j, -5.0), (3 + 4j, 3 - 4j, -1.0))
    xs = crossings(bad)
    assert len(xs) == 1
    assert abs(np.imag(bad.at(xs[0]))) < 1e-10 * abs(bad.at(xs[0]))
    assert np.imag(bad.at(xs[0] * 0.9)) * np.imag(bad.at(xs[0] * 1.1)) < 0
    rep = check(bad)
    assert not rep.passive and rep.violations_hz[0][0] == pytest.approx(xs[0])
    fixed, rep2, cost = enforce(bad, F, bad.at(F))
    assert rep2.passive and cost > 0
    grid = np.logspace(-4, 7, 20001)
    assert np.all(np.imag(fixed.at(grid)) >= 0) and fixed.dc().real > 0


@pytest.mark.parametrize("order", range(1, 9))
def test_viton_fits_are_stable_and_passive_at_every_order(order):
    f, K = viton()
    for method in ("vf", "maxwell"):
        res = fit_stiffness(f, K, order=order, method=method)
        assert res.stable and res.passive
        grid = np.logspace(-4, 7, 20001)
        assert np.all(np.imag(res.model.at(grid)) >= 0)
        assert res.max_rel_error == pytest.approx(np.max(np.abs(res.model.at(f) - K) / np.abs(K)))


def test_viton_error_versus_order():
    """Table 1 of isolation-stack-modeling.txt. Measured here: vector fitting reaches
    3.4% at order 6; a generalized Maxwell model (real poles) stalls near 11%."""
    f, K = viton()
    vf = [fit_stiffness(f, K, order=n).max_rel_error for n in range(1, 9)]
    gm = [fit_stiffness(f, K, order=n, method="maxwell").max_rel_error for n in range(1, 9)]
    assert min(vf[:6]) < 0.05
    assert 0.09 < min(gm) < 0.13
    assert min(vf) < min(gm)


def test_trust_chooses_which_part_is_honoured():
    f, K = viton()
    k1 = fit_stiffness(f, K, order=6, trust="k1")
    k2 = fit_stiffness(f, K, order=6, trust="k2")
    assert k1.max_rel_error_storage < k2.max_rel_error_storage
    assert k2.max_rel_error_loss < k1.max_rel_error_loss
    assert k1.trust == "k1" and k2.to_json()["trust"] == "k2"


def test_kramers_kronig_recovers_a_causal_pair():
    fp = FourPole(1.0, 2.0, 1 / (2 * np.pi * 10))
    f = np.concatenate([[0], np.logspace(-3, 7, 4000)])
    rep = kk_check(f, fp.at(f))
    sel = f < 1e4
    assert np.abs(rep.mismatch[sel]).max() < 1e-5
    assert rep.flagged(0.01) == ()


def test_kramers_kronig_flags_the_viton_rows():
    """The tabulated k2 (held beyond 1000 Hz) implies k1 = 2.64 at 100 Hz and 3.96 at
    300 Hz against the table's 2.254 and 4.726 (the issue's numbers, measured here)."""
    f, K = viton()
    rep = kk_check(f, K)
    k = {float(a): b for a, b in zip(rep.freq_hz, rep.implied_storage)}
    assert k[100.0] == pytest.approx(2.635, abs=0.005)
    assert k[300.0] == pytest.approx(3.958, abs=0.005)
    assert set(rep.flagged(0.1)) == {100.0, 300.0}
    with pytest.raises(ValueError, match="does not vanish at 0 Hz"):
        implied_storage([0.0, 10.0], [0.1, 0.1], [5.0], 1.0)


def test_realized_single_stage_matches_the_direct_solve_within_the_fit_error():
    st = example("single-stage-viton")
    fst, fits = fit_springs(st)
    assert all(ft.result.passive and ft.result.stable for ft in fits)
    err_fit = max(ft.result.max_rel_error for ft in fits)
    sys_ = realize(fst)
    H = sys_.freqresp(F)
    exact = frequency_response(fst, F).values
    m = np.abs(exact) > 1e-9 * np.abs(exact).max(axis=0, keepdims=True)
    assert (np.abs(H - exact)[m] / np.abs(exact)[m]).max() < 1e-9     # realization exact
    R = frequency_response(st, F)
    for name in ("Rxx", "Ryy", "Rzz"):
        t = st.resolve_tf(name)
        h = H[:, sys_.outputs.index(t.sensor), sys_.inputs.index(t.excitation)]
        assert np.max(np.abs(h - R.tf(name)) / np.abs(R.tf(name))) <= err_fit


def test_realized_mit_stack_matches_within_the_fit_error_per_stage():
    """4 spring stages in series: in the isolation regime T ~ k^4, so a stiffness error
    of e shows as about 4 e in Txx and Tzz."""
    st = example("mit-stack-a")
    fst, fits = fit_springs(st)
    err_fit = max(ft.result.max_rel_error for ft in fits)
    sys_ = realize(fst)
    f = np.logspace(-1, 2, 60)
    H = sys_.freqresp(f)
    exact = frequency_response(fst, f).values
    R = frequency_response(st, f)
    for name in ("Txx", "Tzz"):
        t = st.resolve_tf(name)
        o, i = sys_.outputs.index(t.sensor), sys_.inputs.index(t.excitation)
        assert np.max(np.abs(H[:, o, i] - exact[:, o, i]) / np.abs(exact[:, o, i])) < 1e-9
        assert np.max(np.abs(H[:, o, i] - R.tf(name)) / np.abs(R.tf(name))) <= 4 * 1.1 * err_fit
    # the fits are judged where they matter (issue #16): at the modes, and by the realization's
    # own check against the direct solve of the table stack (relative to each TF's peak)
    assert err_fit < 0.1
    ver = realize(st).verification
    assert ver.ok and ver.max_error < 0.05
    assert all(ft.modal_storage_error < 0.08 and ft.modal_loss_error < 0.08 for ft in fits)


def test_fit_stiffness_cli_json(tmp_path):
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "fit-stiffness", "--viton", "--order", "6", "--json"],
                       capture_output=True, text=True)
    out = json.loads(r.stdout)
    assert set(out) >= {"model", "max_rel_error", "rms_rel_error", "stable", "passive"}
    assert set(out["model"]) == {"d", "e", "poles", "residues"}
    m = out["model"]
    p = np.array([complex(a, b) for a, b in m["poles"]])
    res = np.array([complex(a, b) for a, b in m["residues"]])
    f, K = viton()
    s = 2j * np.pi * f
    Kfit = m["d"] + m["e"] * s + (res[None, :] / (s[:, None] - p[None, :])).sum(axis=1)
    assert np.max(np.abs(Kfit - K) / np.abs(K)) == pytest.approx(out["max_rel_error"], rel=1e-9)
    assert out["stable"] and out["passive"]
    csv_ = tmp_path / "t.csv"
    csv_.write_text("freq_hz,k1,k2\n0,1,0\n10,1.2,0.3\n5,1.1,0.2\n")
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "fit-stiffness", str(csv_)], capture_output=True, text=True)
    assert r.returncode == 2 and "strictly increasing" in r.stderr


def test_ss_cli_fits_mit_stack(capsys):
    from ssstack.app.cli import main
    assert main(["ss", "mit-stack-a", "--json", "--fit-order", "4"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["stable"] and len(out["fits"]) == 2 and all(f["passive"] for f in out["fits"])


def test_rational_block_equals_its_k_to_1e12():
    m = RationalStiffness(2.0, 0.1, (-1 + 5j, -1 - 5j, -3.0), (2 + 1j, 2 - 1j, 4.0))
    A, b, c = m.realization()
    s = 2j * np.pi * np.logspace(-3, 3, 50)
    H = np.array([m.d + m.e * x + c @ np.linalg.solve(x * np.eye(len(b)) - A, b) for x in s])
    np.testing.assert_allclose(H, m.k(s), rtol=1e-12)


def test_fractional_zener_fit_recovers_parameters_within_uncertainties():
    from elastomers.fractional import FractionalZener, fit_fractional_zener, rational_approximation
    true = FractionalZener(1.0, 6.0, 1e-3, 0.45)
    f = np.logspace(-1, 3, 40)
    rng = np.random.default_rng(0)
    K = true.at(f) * (1 + 0.01 * (rng.normal(size=40) + 1j * rng.normal(size=40)))
    fit = fit_fractional_zener(f, K)
    for name in ("k0", "kinf", "tau", "a"):
        assert abs(getattr(fit.model, name) - getattr(true, name)) < 4 * fit.stderr[name]
        assert fit.stderr[name] < 0.1 * getattr(true, name)
    rat, err = rational_approximation(true, 0.1, 1000, order=8)
    assert err < 0.01 and check(rat).passive
    # the fractional material in a stack becomes internal states through its fit
    from dataclasses import replace
    from ssstack import Axis
    st = example("single-stage-viton")
    st = replace(st, springs=tuple(replace(s, axes=tuple(Axis(true.scaled(3e5)) for _ in range(3)))
                                   for s in st.springs))
    fst, fits = fit_springs(st, fmin=0.1, fmax=1000)
    assert len(fits) == 1 and fits[0].result.passive and realize(fst).is_stable()


def test_loss_factor_approximation_error_is_the_causality_floor():
    """A constant loss factor eta is not causal: a causal model with flat loss over a band
    has a storage that rises by about (2 eta / pi) ln(fmax / fmin) across it, so the best
    band fit errs by about half that, (eta / pi) ln(fmax / fmin)."""
    from elastomers.fractional import loss_factor_approximation
    eta = 0.2
    rat, err = loss_factor_approximation(1.0, eta, 1.0, 100.0, order=8)
    assert check(rat).passive
    floor = eta / np.pi * np.log(100.0)
    assert 0.3 * floor < err < 0.7 * floor
    rat, err_small = loss_factor_approximation(1.0, 0.02, 1.0, 100.0, order=8)
    assert err_small < 0.02


def test_four_pole_from_single_stage_data():
    """The 40 m report's Fig. 7(a) cubes-in-compression fit (CGS, per stage; 6.3 kg,
    5-400 Hz): synthetic data with 1% noise gives the parameters back within their
    standard errors."""
    from elastomers.from_data import fit_four_pole, fit_maxwell_from_transmissibility
    rng = np.random.default_rng(1)
    f = np.logspace(np.log10(5), np.log10(400), 120)
    s = 2j * np.pi * f
    true = FourPole(2.17e5, 2.52e5, 75.0)
    T = true.k(s) / (6.3 * s * s + true.k(s))
    Tn = T * np.exp(0.01 * (rng.normal(size=len(f)) + 1j * rng.normal(size=len(f))))
    fit = fit_four_pole(f, Tn, 6.3)
    assert fit.identifiable and not fit.warnings
    for name in ("k1", "k2", "c"):
        assert abs(getattr(fit.model, name) - getattr(true, name)) < 4 * fit.stderr[name]
    gm = fit_maxwell_from_transmissibility(f, T, 6.3, 2)
    assert check(gm).passive
    np.testing.assert_allclose(gm.at(f), true.at(f), rtol=1e-3)


def test_four_pole_warns_when_the_corner_is_outside_the_band():
    """Fig. 7(d), cars in shear: k2/(2 pi c) = 0.12 Hz for a 5-300 Hz fit band."""
    from elastomers.from_data import fit_four_pole
    f = np.logspace(np.log10(5), np.log10(300), 100)
    s = 2j * np.pi * f
    true = FourPole(6.77e5, 6.36e5, 8.66e5)
    T = true.k(s) / (5.9 * s * s + true.k(s))
    fit = fit_four_pole(f, T * np.exp(1e-3 * np.random.default_rng(2).normal(size=len(f))), 5.9)
    assert not fit.identifiable
    # the corner lands wherever the noise puts it, below the band: it is flagged
    # directly, or through the standard errors of k2 and c
    assert any("not separately identifiable (only k1 + k2 is)" in w for w in fit.warnings) or \
        {w.split()[0] for w in fit.warnings if "poorly determined" in w} >= {"k2", "c"}
    assert fit.model.corner_hz < 5.0
    assert fit.model.k1 + fit.model.k2 == pytest.approx(true.k1 + true.k2, rel=0.02)


def test_fractional_and_rational_models_in_stack_files():
    from ssstack.io.stackfile import stack_from_dict, stack_to_dict
    d = {"stack": {"name": "t"},
         "body": [{"name": "b", "mass": 2, "cm": [0, 0, 0], "inertia": [1, 1, 1]}],
         "spring": [{"name": "s", "between": ["ground", "b"], "at": [0, 0, 0],
                     "kx": {"model": "fractional-zener", "k0": "1e4 N/m", "kinf": "6e4 N/m", "tau": "1 ms", "a": 0.45},
                     "ky": {"model": "rational", "d": 3.0, "e": 0.0, "poles": [[-30.0, 0.0]], "residues": [[-20.0, 0.0]]},
                     "kz": 1e4}]}
    st = stack_from_dict(d)
    assert st.springs[0].axes[0].stiffness.tau == pytest.approx(1e-3)
    assert stack_from_dict(stack_to_dict(st)) == st
