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
    r = subprocess.run([sys.executable, "-m", "ssstack.cli", "reduce", "40m-cubes", "--tol", "0.01", "--out",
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
    from ssstack.noise import noise_budget
    from ssstack.plots import hsv_plot, noise_plot, sigma_plot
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
