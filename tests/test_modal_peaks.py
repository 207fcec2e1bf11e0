"""Newton peak refinement on a modal form (reduction/modal_peaks.py): the closed-form derivatives of
sigma_max^2 against central differences, and the refined peaks against a dense sampling."""

import numpy as np
import pytest

from reduction.descriptor import DescriptorSystem
from reduction.modal_peaks import kernel, modal_mu, newton_peaks
from reduction.norms import ModalForm, local_maxima
from reduction.rounding import roundoff_floor


def _form(p, m, n=10, seed=1):
    rng = np.random.default_rng(seed)
    lam = -rng.uniform(0.01, 0.1, n) + 1j * rng.uniform(1, 3, n)
    K = rng.normal(size=(n, p * m)) + 1j * rng.normal(size=(n, p * m))
    return lam, K, rng.normal(size=(p, m))


@pytest.mark.parametrize("p, m", [(5, 3), (3, 5), (2, 2), (1, 1), (4, 1)])
def test_derivatives_match_central_differences(p, m):
    lam, K, D = _form(p, m)
    w = np.array([1.0, 1.5, 2.2])
    mu, d1, d2 = modal_mu(lam, K, D, w)
    h = 1e-5
    up, down = modal_mu(lam, K, D, w + h)[0], modal_mu(lam, K, D, w - h)[0]
    assert np.allclose((up - down) / (2 * h), d1, rtol=1e-5)
    assert np.allclose((up - 2 * mu + down) / h ** 2, d2, rtol=1e-4)


def test_newton_peaks_reach_the_sampled_maximum():
    lam, K, D = _form(3, 2, n=6, seed=3)
    w = np.linspace(0.5, 3.5, 200001)
    s = np.sqrt(modal_mu(lam, K, D, w)[0])
    i = int(np.argmax(s))
    x, v, _, _, done = newton_peaks(lam, K, D, np.array([w[i - 2000]]), np.array([w[i + 2000]]),
                                    np.array([w[i - 1000]]), np.array([s[i - 1000]]), 1e-12)
    assert done[0] and v[0] >= s[i] * (1 - 1e-12)         # at least the dense sampling's best
    assert abs(x[0] - w[i]) < 2 * (w[1] - w[0])


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
@pytest.mark.parametrize("p, m", [(5, 3), (3, 5), (2, 2), (1, 1), (4, 1), (1, 3)])
def test_compiled_kernels_agree_with_numpy(p, m):
    """The numba kernels (grid sigma_max, the Newton steps) against the numpy code they replace, which
    is the fallback without numba: the grid values to round-off, the Newton iterates step for step."""
    lam, _, D = _form(p, m, n=12, seed=5)
    rng = np.random.default_rng(9)
    CV, WB = rng.normal(size=(p, 12)) + 1j * rng.normal(size=(p, 12)), rng.normal(size=(12, m)) + 0j
    form = ModalForm(parts=(lam, CV, WB, D))
    K = form.K
    w = np.linspace(0.2, 4.0, 301)
    ref = form.smax(w, engine="numpy")
    assert np.allclose(form.smax(w, engine="kernel"), ref, rtol=1e-12, atol=1e-13 * ref.max())
    i = local_maxima(ref, 4)
    args = (lam, K, D, w[np.maximum(np.array(i) - 1, 0)], w[np.minimum(np.array(i) + 1, len(w) - 1)], w[i], ref[i])
    got, want = newton_peaks(*args, 1e-12, engine="kernel"), newton_peaks(*args, 1e-12, engine="numpy")
    for a, b in zip(got, want):
        assert np.allclose(a, b, rtol=1e-10, atol=0) if a.dtype != bool else np.array_equal(a, b)


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
@pytest.mark.parametrize("p, m", [(5, 3), (2, 4), (1, 1)])
def test_compiled_roundoff_floor_agrees_with_numpy(p, m):
    rng = np.random.default_rng(11)
    k = 7
    A = rng.normal(size=(k, k)) - 4 * np.eye(k)
    red = DescriptorSystem(np.eye(k), A, rng.normal(size=(k, m)), rng.normal(size=(p, k)), np.zeros((p, m)))
    lam, V = np.linalg.eig(A)
    W = np.linalg.inv(V)
    modal = (V, W, red.C @ V, W @ red.B)
    rounding = (1e-14 * np.abs(rng.normal(size=(k, k))), 1e-14 * np.abs(rng.normal(size=(k, m))),
                1e-14 * np.abs(rng.normal(size=(p, k))))
    got, want = (roundoff_floor(red, 0.7, *rounding, 1e-30, lam, modal, engine=e) for e in ("kernel", "numpy"))
    assert got > 1e-30 and np.isclose(got, want, rtol=1e-12)


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
@pytest.mark.parametrize("p, m", [(5, 3), (2, 3), (1, 1)])
def test_compiled_grid_takes_a_real_systems_pairs_and_real_modes(p, m):
    """A real system's conjugate pairs and real modes (half the kernel's work) against numpy's sum
    over all modes."""
    rng = np.random.default_rng(4)
    n = 14
    A = rng.normal(size=(n, n)) - 3.5 * np.eye(n)
    form = ModalForm(DescriptorSystem(np.eye(n), A, rng.normal(size=(n, m)), rng.normal(size=(p, n)),
                                      rng.normal(size=(p, m))))
    lam = form.lam
    assert np.any(lam.imag > 0) and np.any(lam.imag == 0)      # both kinds of mode are there
    w = np.geomspace(0.05, 50, 400)
    ref = form.smax(w, engine="numpy")
    assert np.allclose(form.smax(w, engine="kernel"), ref, rtol=1e-12, atol=1e-13 * ref.max())


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_compiled_modal_gramians_agree_with_numpy():
    """The modal Gramians formed in one compiled pass against numpy's (and both against the Lyapunov
    solution mapped to the real modal coordinates)."""
    import scipy.linalg

    from reduction.gramians import modal_factors, real_modal
    rng = np.random.default_rng(2)
    n = 12
    A = rng.normal(size=(n, n)) - 4 * np.eye(n)
    B, C = rng.normal(size=(n, 2)), rng.normal(size=(3, n))
    rm = real_modal(A)
    assert len(rm.pairs)                    # complex pairs: the 2 x 2 blocks are exercised
    (LPk, LQk), (LPn, LQn) = (modal_factors(rm, B, C, engine=e) for e in ("kernel", "numpy"))
    P = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    Pr = rm.Wr @ P @ rm.Wr.T
    for L in (LPk, LPn):
        assert np.allclose(L @ L.T, Pr, rtol=0, atol=1e-10 * np.abs(Pr).max())
    assert np.allclose(LQk @ LQk.T, LQn @ LQn.T, rtol=0, atol=1e-13 * np.abs(LQn @ LQn.T).max())


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_compiled_balancing_takes_the_scaling_of_lapack():
    """The compiled balancing (:func:`reduction.modal_kernel.balance`) against LAPACK's ``dgebal``
    (scaling only) on matrices whose rows and columns are up to 1e16 apart, some entries zero: the same
    powers of 2, the same scaled matrix (bit for bit: powers of 2 scale exactly)."""
    from scipy.linalg.lapack import dgebal

    from reduction.modal_kernel import balance
    rng = np.random.default_rng(5)
    for _ in range(60):
        n = int(rng.integers(1, 40))
        A = rng.normal(size=(n, n)) * 10.0 ** rng.uniform(-8, 8, (n, 1)) * 10.0 ** rng.uniform(-8, 8, (1, n))
        A[rng.random((n, n)) < rng.uniform(0, 0.7)] = 0.0
        As, _, _, s, _ = dgebal(A, scale=1, permute=0)
        X, s2 = balance(A)
        assert np.array_equal(s2, s) and np.array_equal(X, As)
    X, s2 = balance(np.array([[1e-200, 1.0], [1.0, 1.0]]) * 1e-150)     # norms near underflow: not taken
    assert len(s2) == 0


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_compiled_modal_norms_agree_with_numpy():
    """The eigenvector norms and the bound's mode sums in compiled passes against numpy's, and the norms
    against those of the complex eigenvectors formed explicitly."""
    from reduction.gramians import real_modal
    from reduction.modal_kernel import mode_peak_sums, vector_norms
    rng = np.random.default_rng(4)
    n = 11
    A = rng.normal(size=(n, n)) - 4 * np.eye(n)
    B, C = rng.normal(size=(n, 2)), rng.normal(size=(3, n))
    rm = real_modal(A)
    assert len(rm.pairs)
    V, W = rm.complex()
    vn, wn = vector_norms(rm.Vr, rm.Wr, rm.pairs)
    assert np.allclose(vn, np.linalg.norm(V, axis=0), rtol=1e-14)
    assert np.allclose(wn, np.linalg.norm(W, axis=1), rtol=1e-12)
    CV, WB = C @ V, W @ B
    a, b = mode_peak_sums(rm.lam, CV, WB, vn, wn)
    re = np.abs(rm.lam.real)
    assert np.isclose(a, np.sum(np.linalg.norm(CV, axis=0) * wn / re), rtol=1e-13)
    assert np.isclose(b, np.sum(np.linalg.norm(WB, axis=1) * vn / re), rtol=1e-13)


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_compiled_local_maxima_agree_with_numpy():
    """The grid's local maxima in one compiled pass against numpy's, ties and plateaus included (values
    rounded to one or two digits): the same indices in the same (stable, largest first) order."""
    from reduction.modal_kernel import local_maxima as compiled
    rng = np.random.default_rng(8)
    for _ in range(300):
        v = np.round(rng.random(int(rng.integers(1, 50))), int(rng.integers(1, 3)))
        count = int(rng.integers(1, 8))
        left = np.concatenate([[True], v[1:] >= v[:-1]])
        right = np.concatenate([v[:-1] >= v[1:], [True]])
        idx = np.flatnonzero(left & right)
        assert compiled(v, count).tolist() == idx[np.argsort(-v[idx], kind="stable")][:count].tolist()


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_compiled_pole_grid_agrees_with_numpy():
    """The pole-anchored grid in one compiled pass against the numpy construction it replaces (log-spaced
    points from a tenth of the slowest pole to ten times the fastest, 48 a decade, 100 to 400, and the
    poles' frequencies; sorted, unique): the same number of points, each to 1e-13."""
    import math

    from reduction.modal_kernel import pole_grid
    from reduction.norms import PER_DECADE
    rng = np.random.default_rng(6)
    for _ in range(50):
        n = int(rng.integers(1, 60))
        lam = -10 ** rng.uniform(-3, 1, n) + 1j * 10 ** rng.uniform(-2, 4, n) * (rng.random(n) < 0.7)
        lam[0] = 0.0 if rng.random() < 0.2 else lam[0]
        mag = np.abs(lam)
        lo, hi = math.log(mag[mag > 0].min() / 10), math.log(mag.max() * 10)
        count = min(max(math.ceil(PER_DECADE * (hi - lo) / math.log(10)), 100), 400)
        want = np.unique(np.concatenate([np.exp(np.linspace(lo, hi, count)), lam.imag[lam.imag > 0]]))
        got = pole_grid(lam, float(PER_DECADE), 100, 400)
        assert len(got) == len(want) and np.allclose(got, want, rtol=1e-13, atol=0)


@pytest.mark.skipif(kernel() is None, reason="numba is not installed")
def test_compiled_grid_newton_is_maxima_brackets_and_newton():
    """The fused kernel (grid maxima, the kept candidates' brackets, the Newton steps) against the same
    steps taken one by one: the numpy maxima, the candidates within the margin, ``newton_peaks``."""
    from reduction.modal_kernel import grid_newton
    from reduction.modal_peaks import NEWTON_STEPS, PREDICT
    from reduction.norms import GRID_MARGIN
    lam, _, D = _form(3, 2, n=12, seed=7)
    rng = np.random.default_rng(3)
    form = ModalForm(parts=(lam, rng.normal(size=(3, 12)) + 1j * rng.normal(size=(3, 12)),
                            rng.normal(size=(12, 2)) + 0j, D))
    w = np.geomspace(0.1, 10.0, 257)
    vals = form.smax(w, engine="numpy")
    i = np.array(local_maxima(vals, 6))
    i = i[vals[i] >= GRID_MARGIN * vals[i].max()]
    want = newton_peaks(lam, form.K, D, w[np.maximum(i - 1, 0)], w[np.minimum(i + 1, len(w) - 1)], w[i], vals[i],
                        1e-12, engine="kernel")
    got = grid_newton(lam, form.K, D.astype(complex), w, vals, 6, GRID_MARGIN, 1e-12, PREDICT, NEWTON_STEPS)
    for a, b in zip(got, want):
        assert np.array_equal(a, b)
