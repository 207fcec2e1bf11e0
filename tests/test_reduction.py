"""Balanced truncation, norms and worst-case gains."""

import json
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings

from reduction.balanced import balanced_truncation, error_system
from reduction.descriptor import DescriptorSystem
from reduction.norms import h2_norm, hinf_norm, hinf_norm_ab13dd, quadrature_sum, sigma
from ssstack import example, frequency_response, realize

from strategies import stacks


@pytest.fixture(scope="module")
def cubes():
    return realize(example("40m-cubes"))


def test_hinf_norm_matches_ab13dd(cubes):
    g, f = hinf_norm(cubes)
    g2, f2 = hinf_norm_ab13dd(cubes)
    assert g == pytest.approx(g2, rel=1e-9) and f == pytest.approx(f2, rel=1e-6)


def test_hinf_and_h2_of_a_sdof_closed_form():
    m, c, k = 2.0, 0.3, 50.0
    sys_ = DescriptorSystem(np.diag([1.0, m]), [[0, 1], [-k, -c]], [[0], [1]], [[1, 0]], [[0]])
    wn, z = np.sqrt(k / m), c / (2 * np.sqrt(k * m))
    peak = 1 / (2 * z * np.sqrt(1 - z * z)) / k
    g, f = hinf_norm(sys_)
    assert g == pytest.approx(peak, rel=1e-10)
    assert f == pytest.approx(wn * np.sqrt(1 - 2 * z * z) / (2 * np.pi), rel=1e-6)
    assert h2_norm(sys_) == pytest.approx(np.sqrt(1 / (2 * c * k)), rel=1e-10)


@pytest.mark.parametrize("order", [4, 10, 20])
@pytest.mark.parametrize("method", ["truncate", "matchdc"])
def test_error_within_bound_on_the_40m_stack(cubes, order, method):
    res = balanced_truncation(cubes, order=order, method=method)
    assert res.achieved_error <= res.bound * (1 + 1e-8)
    assert res.reduced.is_stable() and res.order == order and res.full_order == 72
    assert np.all(np.diff(res.hsv) <= 0)
    if method == "matchdc":
        np.testing.assert_allclose(res.reduced.dc_gain(), cubes.dc_gain(), atol=1e-9)
    # the reduced FRF against the direct solve, within the bound
    f = np.logspace(-1, 3, 200)
    R = frequency_response(example("40m-cubes"), f).values
    H = res.reduced.freqresp(f)
    assert np.abs(H - R).max() <= res.bound * (1 + 1e-6)


def test_order_from_tolerance(cubes):
    res = balanced_truncation(cubes, tol=0.01)
    assert res.bound <= 0.01 * hinf_norm(cubes)[0]
    smaller = balanced_truncation(cubes, order=res.order - 1)
    assert smaller.bound > 0.01 * hinf_norm(cubes)[0]


@settings(max_examples=10, deadline=None)
@given(stacks(max_bodies=3, realizable=True))
def test_error_within_bound_on_random_stacks(st):
    sys_ = realize(st).select(inputs=["z_g", "f0"], outputs=["u0", "u1"])
    res = balanced_truncation(sys_, order=max(2, sys_.order // 4))
    assert res.achieved_error <= res.bound * (1 + 1e-6) + 1e-12 * hinf_norm(sys_)[0]


def test_sigma_and_quadrature_sum(cubes):
    f = np.logspace(0, 2, 50)
    smax, smin = sigma(cubes, f, inputs=["x_g", "y_g", "z_g"], outputs=["x_cm"])
    H = cubes.freqresp(f)[:, cubes.outputs.index("x_cm"), :]
    np.testing.assert_allclose(smax, quadrature_sum(H.T), rtol=1e-12)   # one output: the norm of the row
    assert np.all(smin <= smax)


def test_reduce_cli_json_and_npz(tmp_path):
    out = tmp_path / "r.npz"
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "reduce", "40m-cubes", "--tol", "0.01", "--out",
                        str(out), "--json"], capture_output=True, text=True)
    data = json.loads(r.stdout)
    assert set(data) >= {"order", "full_order", "hsv", "bound", "achieved_error"}
    assert data["achieved_error"] <= data["bound"]
    red = DescriptorSystem.from_npz(out)
    full = realize(example("40m-cubes"))
    assert hinf_norm(error_system(full, red))[0] <= data["bound"]


def test_plots_of_reduction_sigma_and_noise(cubes, tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    from ssstack.frequency.noise import noise_budget
    from ssstack.app.plots import hsv_plot, noise_plot, sigma_plot
    res = balanced_truncation(cubes, order=10)
    fig = hsv_plot(res)
    assert "Hankel" in fig.axes[0].get_ylabel()
    f = np.logspace(0, 2, 50)
    smax, smin = sigma(cubes, f, inputs=["x_g", "y_g", "z_g"], outputs=["x_cm"])
    fig2 = sigma_plot(f, smax, smin, label="40m-cubes x_cm", unit="m/m")
    assert fig2.axes[0].get_xscale() == "log"
    fig3 = noise_plot(noise_budget(example("40m-cubes"), np.logspace(-1, 1, 40)))
    fig3.savefig(tmp_path / "n.png")
    assert (tmp_path / "n.png").stat().st_size > 1000


def _modal_system(seed=1, n_modes=12, zeta=0.02):
    """A well-scaled random system with modes at 1..100 Hz, hidden by an orthogonal change of basis."""
    import scipy.linalg as sl
    rng = np.random.default_rng(seed)
    n = 2 * n_modes
    A = np.zeros((n, n))
    for i, f in enumerate(np.geomspace(1, 100, n_modes)):
        w = 2 * np.pi * f
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-w * w, -2 * zeta * w]]
    T = sl.qr(rng.normal(size=(n, n)))[0]
    return DescriptorSystem(np.eye(n), T @ A @ T.T, T @ rng.normal(size=(n, 2)), rng.normal(size=(2, n)) @ T.T,
                            np.zeros((2, 2)))


@pytest.mark.parametrize("name", ["single-stage-viton", "40m-cubes", "40m-cars", "mit-stack-a"])
def test_error_within_bound_on_every_bundled_example(name):
    from ssstack.statespace.fitted import fit_springs
    sys_ = realize(fit_springs(example(name))[0])
    res = balanced_truncation(sys_, tol=0.01)
    assert res.achieved_error <= res.bound * (1 + 1e-8)
    assert res.bound <= 0.01 * hinf_norm(sys_)[0] and res.reduced.is_stable()
    # well-damped stacks keep the claim, and its margin exceeds the computed uncertainty
    assert res.bound_guaranteed and res.reason == "", res.reason
    assert res.bound - res.achieved_error >= res.roundoff_floor + res.bound_uncertainty


def test_hammarling_factors_solve_the_lyapunov_equations():
    import scipy.linalg as sl
    from reduction.balanced import _hammarling
    s = _modal_system()
    A, B, C = s.A, s.B, s.C
    T, Z = sl.schur(A, output="real")
    LP, LQ = _hammarling(T, Z, B, "T"), _hammarling(T, Z, C, "N")
    P, Q = LP @ LP.T, LQ @ LQ.T
    # backward-stable: residual at round-off of the terms (|A| |P|)
    assert np.abs(A @ P + P @ A.T + B @ B.T).max() <= 1e-12 * np.abs(A).max() * np.abs(P).max() * s.order
    assert np.abs(A.T @ Q + Q @ A + C.T @ C).max() <= 1e-12 * np.abs(A).max() * np.abs(Q).max() * s.order


def test_modal_gramian_factors_solve_the_lyapunov_equations():
    """The closed-form modal Gramians (reduction/gramians.py) on a system with complex pairs and
    real poles (an overdamped mode) together: Lyapunov residuals at round-off, and the Hankel
    singular values equal Hammarling's on the same system (both computed, independently)."""
    import scipy.linalg as sl
    from reduction.balanced import _hammarling
    from reduction.gramians import modal_factors, modal_route, real_modal
    rng = np.random.default_rng(5)
    blocks = [[[0, 1], [-4.0, -10.0]]]               # an overdamped mode: two real poles
    blocks += [[[0, 1], [-w * w, -0.04 * w]] for w in 2 * np.pi * np.geomspace(1, 100, 11)]
    A0 = sl.block_diag(*blocks)
    n = A0.shape[0]
    T0 = np.linalg.qr(rng.normal(size=(n, n)))[0]
    A = T0 @ A0 @ T0.T
    s = DescriptorSystem(np.eye(n), A, T0 @ rng.normal(size=(n, 2)), rng.normal(size=(2, n)) @ T0.T, np.zeros((2, 2)))
    rm = real_modal(A)
    assert np.sum(np.abs(rm.lam.imag) == 0) >= 2 and len(rm.pairs) and modal_route(rm)
    Lp, Lq = modal_factors(rm, s.B, s.C)
    P = rm.Vr @ Lp @ Lp.T @ rm.Vr.T
    Q = rm.Wr.T @ Lq @ Lq.T @ rm.Wr
    assert np.abs(A @ P + P @ A.T + s.B @ s.B.T).max() <= 1e-12 * np.abs(A).max() * np.abs(P).max() * n
    assert np.abs(A.T @ Q + Q @ A + s.C.T @ s.C).max() <= 1e-12 * np.abs(A).max() * np.abs(Q).max() * n
    T, Z = sl.schur(A, output="real")
    h_ham = np.linalg.svd(_hammarling(T, Z, s.C, "N").T @ _hammarling(T, Z, s.B, "T"), compute_uv=False)
    h_mod = np.linalg.svd(Lq.T @ Lp, compute_uv=False)
    assert np.allclose(h_mod[:n // 2], h_ham[:n // 2], rtol=1e-9)


def test_ill_conditioned_eigenvectors_take_the_schur_route():
    """A nearly defective A (a Jordan-like pair 1e-9 apart) fails the modal route's condition
    test; the reduction then goes through Schur and Hammarling and still meets its bound."""
    from reduction.gramians import modal_route, real_modal
    A = np.diag([-1.0, -1.0 - 1e-9, -2.0, -3.0, -5.0, -8.0])
    A[0, 1] = 1.0
    rng = np.random.default_rng(3)
    T = np.linalg.qr(rng.normal(size=(6, 6)))[0]
    s = DescriptorSystem(np.eye(6), T @ A @ T.T, T @ rng.normal(size=(6, 1)), rng.normal(size=(1, 6)) @ T.T,
                         np.zeros((1, 1)))
    assert not modal_route(real_modal(np.array(s.A)))
    res = balanced_truncation(s, order=3)
    assert res.achieved_error <= res.bound * (1 + 1e-8) and res.reduced.is_stable()


def test_frequency_limited_gramian_is_the_band_integral():
    from reduction.balanced import _band_factor
    s = _modal_system()
    lam, V = np.linalg.eig(s.A)
    W = np.linalg.inv(V)
    w = np.linspace(2 * np.pi * 3, 2 * np.pi * 10, 100001)
    X = np.linalg.solve(1j * w[:, None, None] * np.eye(s.order) - s.A, s.B)
    Pq = np.trapezoid(np.einsum("fim,fjm->fij", X, X.conj()).real, w, axis=0) / np.pi
    L = _band_factor(lam, V, W, s.B, (w[0], w[-1]))
    assert np.abs(L @ L.T - Pq).max() <= 1e-7 * np.abs(Pq).max()


def test_frequency_limited_truncation_is_better_in_its_band():
    s = _modal_system()
    band = (3.0, 10.0)      # three of the twelve modes
    fl = balanced_truncation(s, order=6, band=band)
    std = balanced_truncation(s, order=6)
    std_band = hinf_norm(error_system(s, std.reduced), band=band)[0]
    assert fl.band_error < std_band / 3
    assert fl.reduced.is_stable() and not fl.bound_guaranteed
    assert fl.band_error <= fl.achieved_error * (1 + 1e-12)
    f = np.linspace(*band, 300)      # the band error against a dense evaluation in the band
    assert np.linalg.svd(s.freqresp(f) - fl.reduced.freqresp(f), compute_uv=False)[:, 0].max() <= fl.band_error * (1 + 1e-8)


def test_frequency_limited_on_the_40m_stack_against_the_direct_solve(cubes):
    res = balanced_truncation(cubes, order=10, band=(5, 50))
    f = np.geomspace(5, 50, 120)
    R = frequency_response(example("40m-cubes"), f).values
    smax = np.linalg.svd(R - res.reduced.freqresp(f), compute_uv=False)[:, 0]
    assert smax.max() <= res.band_error * (1 + 1e-6)
    assert res.band_error < hinf_norm(error_system(cubes, balanced_truncation(cubes, order=10).reduced),
                                      band=(5, 50))[0]


def test_polynomial_part_is_kept_exactly():
    """An index-2 block (G contains s * K) and an index-1 block, mixed into a dense pencil."""
    import scipy.linalg as sl
    from reduction.balanced import proper_polynomial_split
    p = _modal_system()
    N = np.array([[0, 1.0], [0, 0]])
    Ep, Ap = sl.block_diag(N, N, [[0.0]]), sl.block_diag(np.eye(2), np.eye(2), [[2.0]])
    B2 = np.array([[0, 0], [-1, 0], [0, 0], [0, -1], [1, 1]]) * 1e-3
    C2 = np.array([[1, 0, 0.5, 0, 1], [0, 0, 1, 0, 0]])
    poly_true = DescriptorSystem(Ep, Ap, B2, C2, np.zeros((2, 2)))
    rng = np.random.default_rng(5)
    n = p.order + 5
    Ql, Qr = sl.qr(rng.normal(size=(n, n)))[0], sl.qr(rng.normal(size=(n, n)))[0]
    full = DescriptorSystem(Ql @ sl.block_diag(p.E, Ep) @ Qr, Ql @ sl.block_diag(p.A, Ap) @ Qr,
                            Ql @ np.vstack([p.B, B2]), np.hstack([p.C, C2]) @ Qr, np.zeros((2, 2)))
    assert not full.e_invertible
    f = np.logspace(-1, 4, 60)
    truth = p.freqresp(f) + poly_true.freqresp(f, method="dense")
    proper, poly = proper_polynomial_split(full)
    assert proper.order == p.order and poly.order == 5   # all infinite eigenvalues
    np.testing.assert_allclose(proper.freqresp(f) + poly.freqresp(f, method="dense"), truth,
                               atol=1e-9 * np.abs(truth).max())
    res = balanced_truncation(full, order=8)
    assert res.polynomial_order == 5 and res.achieved_error <= res.bound
    Hr = res.reduced.freqresp(f, method="dense")
    err = np.linalg.svd(truth - Hr, compute_uv=False)[:, 0]
    assert err.max() <= res.bound * (1 + 1e-6)
    # the growing part (s * 1e-3 at 10 MHz is 6e4) is there exactly: the error stays bounded
    fh = np.array([1e7])
    Hh = p.freqresp(fh) + poly_true.freqresp(fh, method="dense")
    assert np.abs(Hh).max() > 100 * res.bound
    assert np.abs(Hh - res.reduced.freqresp(fh, method="dense")).max() <= res.bound


def test_an_unstable_band_truncation_falls_back_to_the_stable_variant(cubes):
    """Gawronski-Juang truncation of 40m-cubes to 17 states in 5-50 Hz is unstable; the
    result is the stability-preserving variant, never an unstable model."""
    from reduction.balanced import _band_factor, _project
    A = np.linalg.solve(cubes.E, cubes.A)
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    bw = (2 * np.pi * 5, 2 * np.pi * 50)
    red, _, _, _ = _project(A, np.linalg.solve(cubes.E, cubes.B), cubes.C, cubes.D,
                         _band_factor(lam, V, W, np.linalg.solve(cubes.E, cubes.B), bw),
                         _band_factor(lam, W.T, V.T, cubes.C.T, bw), 17, None, None, "truncate", cubes)
    assert not red.is_stable()
    res = balanced_truncation(cubes, order=17, band=(5, 50))
    assert res.variant == "gugercin-antoulas" and res.reduced.is_stable()
    assert res.band_error <= res.achieved_error * (1 + 1e-12)


def test_done_when_mit_stack_a_reduced_model_is_within_the_printed_bound(tmp_path):
    """Issue #5: `ssstack reduce mit-stack-a --tol 0.01 --out r.npz --json`, checked by anyone
    from the npz and `ssstack ss` (here: a dense grid of plain numpy evaluations)."""
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "reduce", "mit-stack-a", "--tol", "0.01", "--out",
                        str(tmp_path / "r.npz"), "--json"], capture_output=True, text=True, check=True)
    data = json.loads(r.stdout)
    subprocess.run([sys.executable, "-m", "ssstack.app.cli", "ss", "mit-stack-a", "--out", str(tmp_path / "full.npz")],
                   capture_output=True, text=True, check=True)
    full, red = DescriptorSystem.from_npz(tmp_path / "full.npz"), DescriptorSystem.from_npz(tmp_path / "r.npz")
    f = np.concatenate([[0.0], np.logspace(-2, 4, 600)])
    err = np.linalg.svd(full.freqresp(f) - red.freqresp(f, method="dense"), compute_uv=False)[:, 0]
    assert err.max() <= data["bound"] and err.max() <= data["achieved_error"] * (1 + 1e-9)
    # the model reduced is the one `ssstack ss` writes (its order follows the fits over the stack's band)
    assert data["order"] < 40 and data["full_order"] == full.order
