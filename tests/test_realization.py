"""Descriptor realizations of stacks against the direct frequency solve."""

import json
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings

from elastomers.models import Constant, FourPole
from reduction.descriptor import AlgebraicStatesEliminated, DescriptorSystem
from ssstack import (Axis, GroundMotion, Node, NotRealizableError, PointLoad, Sensor, Spring, Stack, example,
                     frequency_response, modes, realize)
from ssstack.app.cli import main

from conftest import box_body, sdof_stack
from strategies import stacks

F = np.logspace(-2, 3, 500)   # the band: 0.01-1000 Hz


def assert_matches_direct(stack, f=F, rtol=1e-9, method="auto"):
    """Max relative error <= rtol wherever |T| > 1e-12 of its peak, down to the
    round-off floor of the data.

    The floor is the forward-error bound of an output ``y = C x + D u`` formed in
    double precision (about 450 ulp) from states solved to 1e-13 of the largest
    state: ``1e-13 (|C| |x| + |D| + ||C_i||_1 ||x||_inf)``. It matters only where a
    response is the small difference of large terms:

    * low-frequency cross-couplings: at 0.0102 Hz, x_cm/z_g of 40m-cubes is 2e-8 of
      its peak, and the second-order and first-order formulations, each solved in
      40-digit arithmetic from its own double-precision matrices, differ by 4.9e-9
      relative — no algorithm can do better than the rounding of its input data;
    * velocity outputs at low frequency with viscous dampers: ``q' = v - M^-1 C q
      + M^-1 G_c g`` is a small difference of the velocity state and damper terms.

    These floors are allowed for, nothing else.
    """
    sys_ = realize(stack)
    X = sys_.state_response(f, method)
    H = np.einsum("pn,fnm->fpm", sys_.C, X) + sys_.D
    R = frequency_response(stack, f).values
    peak = np.abs(R).max(axis=0, keepdims=True)
    terms = np.einsum("pn,fnm->fpm", np.abs(sys_.C), np.abs(X)) + np.abs(sys_.D)
    xmax = np.abs(X).max(axis=1)                                     # (nf, m)
    floor = 1e-13 * (terms + np.abs(sys_.C).sum(axis=1)[None, :, None] * xmax[:, None, :])
    mask = np.abs(R) > 1e-12 * peak
    err = np.abs(H - R)
    ok = (err <= rtol * np.abs(R)) | (err <= floor)
    bad = mask & ~ok
    if bad.any():
        k, o, e = np.argwhere(bad)[np.argmax((err / np.abs(R))[bad])]
        raise AssertionError(f"{sys_.outputs[o]}/{sys_.inputs[e]} at {f[k]:.4g} Hz: rel error "
                             f"{err[k, o, e] / abs(R[k, o, e]):.2e}, |T| = {abs(R[k, o, e]):.2e}, "
                             f"floor {floor[k, o, e]:.2e}")
    return sys_, (err[mask] / np.abs(R)[mask]).max()


@pytest.mark.parametrize("name", ["40m-cubes", "40m-cars"])
@pytest.mark.parametrize("method", ["auto", "banded", "dense"])
def test_bundled_four_pole_stacks_match_the_direct_solve(name, method):
    sys_, err = assert_matches_direct(example(name), method=method)
    assert sys_.order == 72 and sys_.e_invertible and sys_.is_stable()
    assert sum(s.endswith(".maxwell") for s in sys_.states) == 36


@settings(max_examples=30, deadline=None)
@given(stacks(max_bodies=4, realizable=True))
def test_random_stacks_match_the_direct_solve(st):
    assert_matches_direct(st, f=np.logspace(-2, 3, 120))


@settings(max_examples=20, deadline=None)
@given(stacks(max_bodies=3, realizable=True, nodes=True))
def test_massless_nodes_make_e_singular_and_still_match(st):
    sys_, _ = assert_matches_direct(st, f=np.logspace(-2, 3, 120))
    from ssstack import assemble
    Cnn = assemble(st).C[-3:, -3:]
    # a massless node is algebraic (E singular) unless dampers give it a first-order equation
    assert sys_.e_invertible == (np.linalg.matrix_rank(Cnn) == 3)


def test_to_control_eliminates_the_algebraic_node_states_and_says_so():
    b = box_body("m", 5.0, (0, 0, 0.1))
    springs = []
    for k, (x, y) in enumerate([(0.2, 0.1), (-0.2, 0.1), (0.0, -0.2)]):
        springs.append(Spring(f"low{k}", "ground", f"n{k}", (x, y, 0.0), (x, y, 0.0),
                              tuple(Axis(Constant(3e4)) for _ in range(3))))
        springs.append(Spring(f"up{k}", f"n{k}", "m", (x, y, 0.0), (x, y, 0.0),
                              tuple(Axis(FourPole(2e4, 1e4, 30.0)) for _ in range(3))))
    nodes = tuple(Node(f"n{k}", (x, y, 0.0)) for k, (x, y) in enumerate([(0.2, 0.1), (-0.2, 0.1), (0.0, -0.2)]))
    st = Stack("series", (b,), tuple(springs), (GroundMotion("z_g", "z"), GroundMotion("x_g", "x")),
               (Sensor.dof("z", b, "z"), Sensor.dof("x", b, "x")), nodes=nodes)
    sys_, _ = assert_matches_direct(st)
    assert set(sys_.algebraic_states) == {f"n{k}.{d}" for k in range(3) for d in "xyz"}
    with pytest.warns(AlgebraicStatesEliminated, match=r"eliminated 9 algebraic states: n0\.x"):
        ctrl = sys_.to_control()
    import control
    w = 2 * np.pi * np.logspace(-1, 2, 50)
    resp = control.frequency_response(ctrl, w)
    np.testing.assert_allclose(np.asarray(resp.frdata), sys_.freqresp(w / 2 / np.pi).transpose(1, 2, 0),
                               rtol=1e-9, atol=1e-12)
    # modes of a stack with massless nodes: condensed, then matched
    m = modes(st)
    assert len(m) == 6 and np.all(m.frequency_hz > 0)


def test_poles_match_the_modes_for_elastic_and_viscous_springs():
    st = example("40m-cubes")
    springs = tuple(replace(s, axes=tuple(Axis(Constant(a.stiffness.k1 + 0.3 * a.stiffness.k2),
                                               damping=a.stiffness.c) for a in s.axes)) for s in st.springs)
    st = replace(st, springs=springs)
    md = modes(st)
    w = 2 * np.pi * md.frequency_hz
    expected = -md.damping_ratio * w + 1j * w * np.sqrt(1 - md.damping_ratio ** 2)
    p = realize(st).poles()
    p = np.sort_complex(p[p.imag > 0])
    np.testing.assert_allclose(np.sort_complex(expected), p, rtol=1e-8)


def test_dc_gain_is_unit_transmissibility_in_the_driven_dof():
    sys_ = realize(example("40m-cubes"))
    G = sys_.dc_gain()
    i = {n: k for k, n in enumerate(sys_.outputs)}
    j = {n: k for k, n in enumerate(sys_.inputs)}
    for out, inp in (("x_cm", "x_g"), ("y_cm", "y_g"), ("z_cm", "z_g"), ("z_edge", "z_g")):
        assert G[i[out], j[inp]] == pytest.approx(1.0, abs=1e-10)
    assert abs(G[i["x_cm"], j["z_g"]]) < 1e-10


def test_reciprocity_of_the_realization():
    st = sdof_stack(cz=20.0)
    pts = [(0.1, 0.05, 0.02), (-0.15, 0.1, 0.0)]
    dirs = [(1, 0, 0.3), (0, 0.2, 1)]
    exc = tuple(PointLoad(f"f{i}", "mass", p, d) for i, (p, d) in enumerate(zip(pts, dirs)))
    sen = tuple(Sensor(f"u{i}", "mass", "point", p, d) for i, (p, d) in enumerate(zip(pts, dirs)))
    H = realize(replace(st, excitations=exc, sensors=sen)).freqresp(F)
    np.testing.assert_allclose(H[:, 0, 1], H[:, 1, 0], rtol=1e-9, atol=1e-16)


def test_acceleration_and_velocity_outputs_have_the_physical_feedthrough():
    m_, k, c = 10.0, 1e4, 25.0
    st = sdof_stack(m_, k, cz=c)
    body = st.bodies[0]
    st = replace(st, sensors=(Sensor.dof("v", body, "z", "velocity"),))
    sys_ = realize(st)
    # a viscous damper to ground: a step of ground displacement gives a velocity jump c/m
    assert sys_.D[0, 0] == pytest.approx(c / m_)
    assert_matches_direct(st)
    st = sdof_stack(m_, k)                                # no damper: acceleration is proper
    sys_ = realize(st)
    j = sys_.inputs.index("z_g")
    assert sys_.D[sys_.outputs.index("a_z"), j] == pytest.approx(k / m_)   # a/z_g -> k/m at high f
    assert sys_.D[sys_.outputs.index("a_z"), sys_.inputs.index("fz")] == pytest.approx(1 / m_)
    assert_matches_direct(st)


def test_improper_acceleration_is_refused():
    with pytest.raises(NotRealizableError, match="sensor 'a_z'.*improper"):
        realize(sdof_stack(cz=5.0))


@pytest.mark.parametrize("name,match", [
    ("mit-stack-a", r"spring 'leg1_s1_1', axis x: a 'table' stiffness needs a passive rational fit"),
    ("single-stage-viton", r"spring 'pad1', axis x: a 'table' stiffness"),
])
def test_table_springs_need_a_fit(name, match):
    with pytest.raises(NotRealizableError, match=match):
        realize(example(name), fit=False)
    assert realize(example(name)).is_stable()     # fitted by default


def test_loss_factor_is_not_realizable_exactly():
    with pytest.raises(NotRealizableError, match="spring 's1', axis x: a constant loss factor"):
        realize(sdof_stack(eta=0.1), fit=False)


def _frf_rows(path):
    import csv
    return [(r["tf"], float(r["freq_hz"]), complex(float(r["re"]), float(r["im"]))) for r in csv.DictReader(path.open())]


def test_ss_npz_evaluated_by_a_third_party_matches_ssstack_frf(tmp_path):
    """The issue's done-when: matrices from `ssstack ss 40m-cubes --out s.npz`, evaluated
    from the npz alone, match `ssstack frf 40m-cubes` to 1e-9.

    * With plain numpy (one unrefined dense LU per frequency): to 1e-9 of each
      transfer function's peak (of the excitation's largest peak for TFs that vanish by
      symmetry). Pointwise, a plain LU loses up to 5 digits in the isolation regime
      (x_cm/x_g at 744 Hz is 3e-13 of its peak while the bottom pads' internal states
      are O(1): forward error ~ eps ||x|| / |y|).
    * With the npz's elimination plan (``DescriptorSystem.from_npz(...).freqresp``):
      pointwise relative 1e-9, judged against max(|T|, 1e-6 x the largest response to
      the same excitation at that frequency).
    """
    npz, csv_ = tmp_path / "s.npz", tmp_path / "f.csv"
    run = lambda *a: subprocess.run([sys.executable, "-m", "ssstack.app.cli", *a], capture_output=True, text=True)  # noqa: E731
    assert run("ss", "40m-cubes", "--out", str(npz)).returncode == 0
    assert run("frf", "40m-cubes", "--out", str(csv_)).returncode == 0
    rows = _frf_rows(csv_)
    z = np.load(npz, allow_pickle=False)
    E, A, B, C, D = (z[k] for k in "EABCD")
    outputs, inputs = list(z["outputs"]), list(z["inputs"])
    freqs = sorted({f for _, f, _ in rows})
    plain = {f: C @ np.linalg.solve(2j * np.pi * f * E - A, B) + D for f in freqs}
    exact = DescriptorSystem.from_npz(npz).freqresp(freqs)
    fi = {f: k for k, f in enumerate(freqs)}
    peak, col = {}, {}
    for tf, f, v in rows:
        exc = tf.split("/")[1]
        peak[tf] = max(peak.get(tf, 0.0), abs(v))
        peak[exc] = max(peak.get(exc, 0.0), abs(v))
        col[f, exc] = max(col.get((f, exc), 0.0), abs(v))
    worst_plain = worst_exact = 0.0
    for tf, f, v in rows:
        sensor, exc = tf.split("/")
        o, i = outputs.index(sensor), inputs.index(exc)
        scale = peak[tf] if peak[tf] > 1e-9 * peak[exc] else peak[exc]
        worst_plain = max(worst_plain, abs(plain[f][o, i] - v) / scale)
        worst_exact = max(worst_exact, abs(exact[fi[f], o, i] - v) / max(abs(v), 1e-6 * col[f, exc]))
    assert worst_plain < 1e-9
    assert worst_exact < 1e-9


def test_ss_cli_json(capsys):
    assert main(["ss", "40m-cars", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["order"] == 72 and out["internal_states"] == 36 and out["algebraic_states"] == 0
    assert out["stable"] is True


def test_ss_cli_error_names_the_sensor(tmp_path):
    """A stack that cannot be realized exits with a one-line error naming why."""
    p = tmp_path / "s.toml"
    p.write_text("""
[stack]
name = "damped"
[[body]]
name = "m"
mass = 2
cm = [0, 0, 0]
inertia = [1, 1, 1]
[spring_type.d]
between = ["ground", "m"]
k = [1e4, 1e4, 1e4]
c = [5, 5, 5]
[[spring]]
name = "a"
type = "d"
at = [0.1, 0, 0]
[[spring]]
name = "b"
type = "d"
at = [-0.1, 0.1, 0]
[[spring]]
name = "c"
type = "d"
at = [0, -0.1, 0]
[[excitation]]
name = "z_g"
ground = "z"
[[sensor]]
name = "acc"
body = "m"
dof = "z"
quantity = "acceleration"
""")
    r = subprocess.run([sys.executable, "-m", "ssstack.app.cli", "ss", str(p)], capture_output=True, text=True)
    assert r.returncode == 2 and "sensor 'acc'" in r.stderr and r.stderr.count("\n") == 1
