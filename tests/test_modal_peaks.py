"""Newton peak refinement on a modal form (reduction/modal_peaks.py): the closed-form derivatives of
sigma_max^2 against central differences, and the refined peaks against a dense sampling."""

import numpy as np
import pytest

from reduction.modal_peaks import modal_mu, newton_peaks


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
