"""Bounds that are bounds (issue 16): whenever balanced truncation says ``bound_guaranteed``,
the error measured independently on a dense grid (plain numpy on E, A, B, C, D) is below
the bound; otherwise the result says why."""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as hs

from reduction.balanced import ReductionError, balanced_truncation
from reduction.rounding import bound_reason as _bound_reason
from reduction.descriptor import DescriptorSystem
from ssstack.app.cli import main

DATA = Path(__file__).parent / "data"


def _G(E, A, B, C, D, w):
    """``C (i w E - A)^-1 B + D`` at every ``w`` (rad/s), one batched dense solve."""
    M = 1j * w[:, None, None] * E[None] - A[None]
    return C[None] @ np.linalg.solve(M, np.broadcast_to(B, (len(w),) + B.shape)) + D[None]


def _dense_grid(*systems, n=3000):
    """A log grid a decade beyond the poles of all systems, plus every pole's imaginary part
    (and its undamped frequency) so that peaks of width 1e-6 of their frequency are hit."""
    p = np.concatenate([scipy.linalg.eigvals(s[1], s[0]) for s in systems])
    p = p[np.isfinite(p) & (np.abs(p) > 0)]
    wi = np.abs(p.imag[p.imag > 0])
    w = np.concatenate([np.geomspace(np.abs(p).min() / 10, np.abs(p).max() * 10, n), wi, np.abs(p),
                        wi * (1 + 1e-8), wi * (1 - 1e-8)])
    return np.unique(w[w > 0])


def dense_error(full, red):
    """``max sigma_max(G - G_r)`` on the dense grid; ``full``, ``red`` are (E, A, B, C, D)."""
    w = _dense_grid(full, red)
    return float(np.linalg.svd(_G(*full, w) - _G(*red, w), compute_uv=False)[:, 0].max())


def _npz(path):
    with np.load(path, allow_pickle=False) as z:
        return tuple(np.asarray(z[k], float) for k in "EABCD")


@pytest.mark.parametrize("name", ["heavy-on-soft-pads", "heavy-on-soft-viton", "two-body-eta1e-6"])
def test_done_when_issue16_stacks_error_below_bound_or_not_guaranteed(tmp_path, capsys, name):
    """The done-when: reduce --tol 1e-3 --json --out r.npz and ss --out f.npz, then the
    error of the npz files on a dense grid, plain numpy."""
    stack = str(DATA / f"{name}.toml")
    assert main(["reduce", stack, "--tol", "1e-3", "--json", "--out", str(tmp_path / "r.npz")]) == 0
    d = json.loads(capsys.readouterr().out)
    assert main(["ss", stack, "--out", str(tmp_path / "f.npz")]) == 0
    err = dense_error(_npz(tmp_path / "f.npz"), _npz(tmp_path / "r.npz"))
    # the reported achieved error is the same quantity (up to the round-off floor)
    assert abs(err - d["achieved_error"]) <= max(d["roundoff_floor"], 1e-6 * err)
    if d["bound_guaranteed"]:
        assert err <= d["bound"] + d["roundoff_floor"]
        assert "reason" not in d
    else:
        assert d["reason"]
    if err > d["bound"] + d["roundoff_floor"] or d["achieved_error"] > d["bound"]:
        assert not d["bound_guaranteed"] and "exceeds" in d["reason"]


def test_reason_names_each_failure():
    assert _bound_reason(1.0, 0.5, 1e-12, 1e-12) == ""
    assert "exceeds" in _bound_reason(1e-11, 6e-11, 1e-13, 0.0)
    assert "exceeds" in _bound_reason(1.0, float("nan"), 0.0, 0.0)
    assert "round-off floor" in _bound_reason(1e-12, 0.0, 1e-9, 0.0)
    assert "margin" in _bound_reason(1.0, 0.99, 0.001, 0.01)


def test_a_band_result_is_not_guaranteed_and_says_why():
    sys_ = _oscillators(np.array([1.0, 3.0, 10.0, 30.0]), np.full(4, 0.05), np.array([1.0, 2.0, 5.0, 1.0]), 0)
    res = balanced_truncation(sys_, order=4, band=(2.0, 12.0))
    d = res.to_json()
    assert d["bound_guaranteed"] is False and "frequency-limited" in d["reason"]
    assert d["bound_uncertainty"] is None and d["roundoff_floor"] > 0


def test_a_well_conditioned_reduction_is_guaranteed_and_its_fields_are_computed():
    sys_ = _oscillators(np.array([1.0, 3.0, 10.0, 30.0]), np.full(4, 0.05), np.array([1.0, 2.0, 5.0, 1.0]), 1)
    res = balanced_truncation(sys_, order=4)
    d = res.to_json()
    assert d["bound_guaranteed"] is True and "reason" not in d
    assert 0 < d["roundoff_floor"] < 1e-8 * d["bound"] and 0 <= d["bound_uncertainty"] < 1e-8 * d["bound"]
    full = tuple(np.asarray(x, float) for x in (sys_.E, sys_.A, sys_.B, sys_.C, sys_.D))
    red = tuple(np.asarray(x, float) for x in (res.reduced.E, res.reduced.A, res.reduced.B, res.reduced.C,
                                                res.reduced.D))
    assert dense_error(full, red) <= res.bound


def _oscillators(f_hz, zeta, mass, seed, n_in=2, n_out=2):
    """``M q'' + C q' + K q = F u``, ``y = S q`` with the chosen modes: ``K = M^1/2 Phi W^2 Phi^T
    M^1/2`` (``Phi`` a random rotation, so the masses are coupled), damping likewise."""
    rng = np.random.default_rng(seed)
    k = len(f_hz)
    Phi = np.linalg.qr(rng.normal(size=(k, k)))[0]
    w = 2 * np.pi * np.asarray(f_hz)
    Mh = np.diag(np.sqrt(mass))
    K = Mh @ Phi @ np.diag(w ** 2) @ Phi.T @ Mh
    Cd = Mh @ Phi @ np.diag(2 * np.asarray(zeta) * w) @ Phi.T @ Mh
    E = scipy.linalg.block_diag(np.eye(k), np.diag(mass))
    A = np.block([[np.zeros((k, k)), np.eye(k)], [-K, -Cd]])
    B = np.vstack([np.zeros((k, n_in)), rng.normal(size=(k, n_in))])
    C = np.hstack([rng.normal(size=(n_out, k)), np.zeros((n_out, k))])
    return DescriptorSystem(E, A, B, C, np.zeros((n_out, n_in)))


@settings(max_examples=40, deadline=None)
@given(k=hs.integers(1, 4), seed=hs.integers(0, 2 ** 31 - 1), data=hs.data())
def test_guaranteed_bounds_hold_on_random_scaled_systems(k, seed, data):
    """Masses 1e-2..1e6 kg, modes 0.05..500 Hz, damping ratios 1e-6..0.3 (log-uniform), a
    random order and method: when the bound is claimed, the dense-grid error is below it
    (the slack is the result's own computed round-off floor)."""
    logs = hs.lists(hs.floats(0, 1), min_size=k, max_size=k)
    mass = 10 ** (-2 + 8 * np.array(data.draw(logs)))
    f_hz = 10 ** (np.log10(0.05) + 4 * np.array(data.draw(logs)))
    zeta = 10 ** (-6 + np.log10(0.3e6) * np.array(data.draw(logs)))
    sys_ = _oscillators(f_hz, zeta, mass, seed)
    order = data.draw(hs.integers(1, 2 * k))
    method = data.draw(hs.sampled_from(["truncate", "matchdc"]))
    try:
        res = balanced_truncation(sys_, order=order, method=method)
    except ReductionError:
        return                                      # a refusal is an answer
    full = tuple(np.asarray(x, float) for x in (sys_.E, sys_.A, sys_.B, sys_.C, sys_.D))
    red = tuple(np.asarray(x, float) for x in (res.reduced.E, res.reduced.A, res.reduced.B, res.reduced.C,
                                                res.reduced.D))
    err = dense_error(full, red)
    if res.bound_guaranteed:
        assert err <= res.bound + res.roundoff_floor, (res.to_json(), err)
    else:
        assert res.reason


def test_an_unstable_truncation_at_round_off_is_refused_with_its_cause_and_a_stable_order():
    """A 39-state realization of a 3-body stack with damping ratios down to 1.5e-7 (a draw of
    test_differential's nearly-undamped property test): order 26 keeps Hankel singular values at
    3e-14 of the largest and splits a pair equal to 6 digits, and rounding moves a pole next to the
    axis across it. It is refused, checked or not (never an unstable result), with the values, and
    order 25, which the error names, reduces to a stable model; its error is not claimed bounded
    (the bound is below the round-off floor)."""
    sys_ = DescriptorSystem.from_npz(Path(__file__).parent / "data" / "nearly-undamped-3body.npz")
    for check in (True, False):
        with pytest.raises(ReductionError, match="order 26 is unstable") as exc:
            balanced_truncation(sys_, order=26, check=check)
        e = exc.value
        assert e.order == 26 and e.stable_order == 25 and "truncation to order 25 is stable" in str(e)
        assert e.hsv[25] <= 1e-13 * e.hsv[0] and abs(e.hsv[25] - e.hsv[26]) <= 1e-5 * e.hsv[25]
    res = balanced_truncation(sys_, order=25)
    assert np.all(res.reduced.poles().real < 0) and not res.bound_guaranteed and res.reason
