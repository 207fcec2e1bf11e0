"""Active isolation: the control plant, the closed loop, specs, and the bundled design."""

import json
import math

import numpy as np
import pytest

from ssstack.app.cli import main
from ssstack.control.controller import Controller
from ssstack.control.loops import closed_loop, loop_responses
from ssstack.control.spec import ControlSpecError, spec_from_dict
from ssstack.model.errors import SsstackError
from ssstack.io.examples import example
from ssstack.model.stack import (Actuator, Axis, Body, ControlSensor, GroundMotion, NoiseASD, PointLoad, Sensor,
                           Spring, Stack)
from ssstack.statespace.plant import control_plant
from ssstack.io.stackfile import stack_from_dict, stack_to_dict
from reduction.descriptor import DescriptorSystem


def _two_bodies():
    """Two 10 kg blocks in series on constant springs (exactly realizable), with an actuator
    between the blocks, one to ground, an inertial geophone and relative sensors."""
    J = ((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1))
    b1 = Body("b1", 10.0, (0, 0, 0.1), J)
    b2 = Body("b2", 10.0, (0, 0, 0.3), J)
    ax = (Axis(2e4, 5.0), Axis(2e4, 5.0), Axis(1e5, 8.0))
    springs = []
    for i, (x, y) in enumerate(((0.1, 0.1), (-0.1, 0.1), (-0.1, -0.1), (0.1, -0.12))):
        springs.append(Spring(f"s1{i}", "ground", "b1", (x, y, 0), (x, y, 0), ax))
        springs.append(Spring(f"s2{i}", "b1", "b2", (x, y, 0.2), (x, y, 0.2), ax))
    exc = (GroundMotion("z_g", "z"), GroundMotion("rx_g", "rx"))
    sens = (Sensor("z_top", "b2", "point", (0.05, 0.02, 0.35), (0, 0, 1)),)
    acts = (Actuator("a_mid", "b1", "b2", (0.05, 0, 0.2), (0, 0, 1), 10.0),
            Actuator("a_gnd", "ground", "b1", (0, 0.05, 0), (0, 0, 1)))
    cs = (ControlSensor("geo", "b2", (0.0, 0.03, 0.35), (0, 0, 1), "velocity", None, NoiseASD(1e-9, 1.0)),
          ControlSensor("rel_g", "b1", (0.02, 0.0, 0.1), (0, 0, 1), "displacement", "ground"),
          ControlSensor("rel_12", "b2", (0.0, 0.0, 0.2), (0, 0.6, 0.8), "displacement", "b1"))
    return Stack("two", (b1, b2), tuple(springs), exc, sens, (), (0, 0, 0), actuators=acts, control_sensors=cs)


def test_plant_realization_matches_direct_solve_and_physics():
    stack = _two_bodies()
    plant = control_plant(stack)
    f = np.geomspace(0.5, 300, 40)
    H = plant.frequency_response(f)
    S = plant.realize().freqresp(f)
    assert np.abs(S - H).max() <= 1e-8 * np.abs(H).max()
    # actuator a_mid = +F on b2 and -F on b1 at its point: the same as two point loads
    pl = (PointLoad("on2", "b2", (0.05, 0, 0.2), (0, 0, 1)), PointLoad("on1", "b1", (0.05, 0, 0.2), (0, 0, -1)))
    from dataclasses import replace

    from ssstack.frequency.solve import frequency_response
    ref = frequency_response(replace(stack, excitations=stack.excitations + pl, tfs=()), f)
    i, j = ref.outputs.index("z_top"), [ref.inputs.index("on2"), ref.inputs.index("on1")]
    k = plant.inputs.index("a_mid")
    assert np.allclose(H[:, 0, k], ref.values[:, i, j[0]] + ref.values[:, i, j[1]], rtol=1e-10, atol=0)
    # a relative sensor against ground reads nothing at DC under ground translation (the stack moves
    # with the ground), and -1 per unit ground tilt times its lever arm is not there either
    H0 = plant.frequency_response([0.0])
    assert abs(H0[0, plant.outputs.index("rel_g"), plant.inputs.index("z_g")]) < 1e-12
    assert abs(H0[0, plant.outputs.index("rel_g"), plant.inputs.index("rx_g")]) < 1e-12
    # the geophone reads velocity: i w times the displacement
    assert abs(H0[0, plant.outputs.index("geo"), plant.inputs.index("z_g")]) < 1e-12


def test_closed_loop_state_space_matches_loop_algebra():
    stack = _two_bodies()
    plant = control_plant(stack)
    sys_ = plant.realize()
    rng = np.random.default_rng(3)
    nu, ny = len(plant.actuators), len(plant.sensors)
    A = -np.diag([5.0, 40.0])
    K = Controller(A, rng.normal(size=(2, ny)) * 10, rng.normal(size=(nu, 2)) * 10, rng.normal(size=(nu, ny)) * 5,
                   plant.sensors, plant.actuators)
    cl = closed_loop(sys_, K, plant.n_w, plant.n_z)
    f = np.geomspace(0.5, 300, 25)
    r = loop_responses(plant.frequency_response(f), K.response(f), plant.n_w, plant.n_z)
    H = cl.freqresp(f)
    nz = plant.n_z
    assert np.allclose(H[:, :nz, :plant.n_w], r["Tzw"], rtol=1e-8, atol=1e-12)
    assert np.allclose(H[:, :nz, plant.n_w:], r["Tzn"], rtol=1e-8, atol=1e-12)
    assert np.allclose(H[:, nz:nz + nu, plant.n_w:], r["Tun"], rtol=1e-8, atol=1e-9)
    # S = I + T_yn
    S = np.eye(ny) + H[:, nz + nu:, plant.n_w:]
    assert np.allclose(S, r["S"], rtol=1e-8, atol=1e-10)


def test_stack_file_round_trip_and_errors():
    stack = _two_bodies()
    back = stack_from_dict(stack_to_dict(stack))
    assert back.actuators == stack.actuators
    assert back.control_sensors[0].noise == stack.control_sensors[0].noise
    assert back.control_sensors == stack.control_sensors
    d = stack_to_dict(stack)
    d["actuator"][0]["between"] = ["b1", "nowhere"]
    with pytest.raises(SsstackError, match=r"actuator\[0\] 'a_mid'\.between: body 'nowhere'"):
        stack_from_dict(d, "x.toml")
    d = stack_to_dict(stack)
    d["control_sensor"][1]["quantity"] = "velocity"
    with pytest.raises(SsstackError, match="relative to ground needs"):
        control_plant(stack_from_dict(d))
    d = stack_to_dict(stack)
    d["control_sensor"][0]["noise"] = {"level": "1e-9 m", "corner": "1 Hz"}
    with pytest.raises(SsstackError, match=r"control_sensor\[0\] 'geo'\.noise\.level"):
        stack_from_dict(d, "x.toml")


def test_spec_errors_name_file_and_key():
    with pytest.raises(ControlSpecError, match=r"s\.toml: controller\.structure"):
        spec_from_dict({"controller": {"structure": "magic"}}, "s.toml")
    with pytest.raises(ControlSpecError, match=r"s\.toml: requirements\.modulus_margin"):
        spec_from_dict({"controller": {"loops": [["a", "b"]]}, "requirements": {"modulus_margin": 2}}, "s.toml")
    with pytest.raises(ControlSpecError, match=r"s\.toml: plant\.bogus"):
        spec_from_dict({"plant": {"bogus": 1}}, "s.toml")
    with pytest.raises(ControlSpecError, match="max_amplification"):
        spec_from_dict({"controller": {"loops": [["a", "b"]]}, "requirements": {"max_amplification": "3 dBx"}}, "s")
    with pytest.raises(ControlSpecError, match=r"s: controller\.starts: expected an integer >= 1"):
        spec_from_dict({"controller": {"loops": [["a", "b"]], "starts": 0}}, "s")
    with pytest.raises(ControlSpecError, match=r"s: controller\.initial"):
        spec_from_dict({"controller": {"loops": [["a", "b"]], "initial": "zeros"}}, "s")
    with pytest.raises(ControlSpecError, match=r"s: controller\.loops: a state-space design started from filters"):
        spec_from_dict({"controller": {"structure": "state-space"}}, "s")
    ok = spec_from_dict({"controller": {"structure": "state-space", "initial": "random"}}, "s")
    assert ok.initial == "random" and ok.rolloff == 0.5 and ok.starts == 1 and ok.rounds == 10


def _peaks(f, s, below):
    """Open-loop resonance peaks: local maxima below ``below`` standing > 1 dB above the half-octave."""
    i = np.nonzero((s[1:-1] > s[:-2]) & (s[1:-1] >= s[2:]))[0] + 1
    return [k for k in i if f[k] < below and 20 * np.log10(s[k] / s[np.searchsorted(f, f[k] / 2):k].min()) > 1]


@pytest.mark.parametrize("name, passive, w, z, tol_db", [
    # the platform's realization carries the VITON table fit (a few % off): 0.5 dB allowance
    ("active-platform", "single-stage-viton", ["z_g"], ["z_cm", "z_corner"], 0.5),
    ("active-40m", "40m-cubes", ["x_g", "z_g"], ["x_cm", "z_cm"], 0.05),
])
def test_bundled_designs_meet_targets_from_npz_alone(tmp_path, capsys, name, passive, w, z, tol_db):
    """The done-when: ssstack control NAME --out, then the claims from closed_loop.npz and the
    passive stack's direct solve alone."""
    out = tmp_path / "design"
    assert main(["control", name, "--out", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("gamma", "peak_reduction_db", "worst_amplification_db", "modulus_margin", "controller_order",
                "design_time_s", "stable_on_full_model"):
        assert key in d
    assert d["stable_on_full_model"] is True
    assert d["controller_order"] <= 8
    cl = DescriptorSystem.from_npz(out / "closed_loop.npz")
    K = np.load(out / "controller.npz")
    assert K["A"].shape[0] == d["controller_order"]
    poles = cl.poles()
    assert np.all(poles[np.isfinite(poles)].real < 0)
    from ssstack.frequency.solve import frequency_response
    f = np.geomspace(0.1, 1000, 1500)
    ol = frequency_response(example(passive), f)
    Hol = np.stack([np.stack([ol.tf(f"{zi}/{wj}") for wj in w], axis=-1) for zi in z], axis=1)
    H = cl.freqresp(f)
    Hcl = H[:, [cl.outputs.index(x) for x in z]][:, :, [cl.inputs.index(x) for x in w]]
    s_ol = np.linalg.svd(Hol, compute_uv=False)[:, 0]
    s_cl = np.linalg.svd(Hcl, compute_uv=False)[:, 0]
    peaks = _peaks(f, s_ol, 15.0)
    assert peaks
    for k in peaks:
        band = (f > f[k] / math.sqrt(2)) & (f < f[k] * math.sqrt(2))
        assert 20 * np.log10(s_ol[k] / s_cl[band].max()) >= 20.0, f[k]
    assert (20 * np.log10(s_cl / s_ol)).max() <= 3.0 + tol_db
    ny = sum(1 for x in cl.inputs if x.startswith("noise:"))
    S = np.eye(ny) + H[:, -ny:, -ny:]
    assert 1 / np.linalg.svd(S, compute_uv=False)[:, 0].max() >= 0.5
    assert d["peak_reduction_db"] >= 20 and d["worst_amplification_db"] <= 3 and d["modulus_margin"] >= 0.5
    if name == "active-40m":
        # the last target: gamma within 20 % of full-order hinfsyn on the same weighted problem
        # (the platform's full-order hinfsyn takes 1.5 minutes: benchmarks/bench_control.py, 1.087)
        import warnings

        from ssstack.control.baselines import hinfsyn_baseline
        from ssstack.control.design import design_plants
        from ssstack.control.spec import bundled_spec
        from ssstack.io.examples import load

        spec = bundled_spec(name)
        plant, full, _, _ = design_plants(load(name), spec, 0)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            h = hinfsyn_baseline(full, full, spec, plant)
        assert h.stable_on_full_model
        assert d["gamma"] <= 1.2 * h.gamma, (d["gamma"], h.gamma)


def test_baselines_on_a_small_plant():
    """hinfsyn and LQG on the same weighted generalized plant: our closed loop of hinfsyn's
    controller is python-control's own lft (so the gammas compare), LQG stabilises, and the
    weighted closed loop of a zero controller is the open loop's."""
    import warnings

    import control

    from ssstack.control.baselines import generalized_plant, hinfsyn_baseline, lqg_baseline
    from ssstack.control.design import design_plants
    from ssstack.control.metrics import weighted_system

    stack = _two_bodies()
    spec = spec_from_dict({"plant": {"disturbances": ["z_g"], "performance": ["z_top"], "sensors": ["geo"],
                                     "actuators": ["a_gnd"], "order": 0},
                           "controller": {"loops": [["geo", "a_gnd"]]},
                           "weights": {"performance": {"poles": ["20 Hz"], "highpass": ["0.1 Hz"]},
                                       "effort": 1e-4, "noise": 0.1}}, "small")
    plant, full, red, _ = design_plants(stack, spec)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        h = hinfsyn_baseline(red, full, spec, plant)
        q = lqg_baseline(red, full, spec, plant)
    assert q.stable_on_full_model and np.isfinite(q.gamma)
    assert h.order == full.order + 2                  # plant + the weight's pole and high-pass
    # python-control's lft of the generalized plant with hinfsyn's controller = our weighted closed loop
    A, B1, B2, C1, C2, D11, D12, D21, D22 = generalized_plant(red, spec, 1, 1)
    P = control.ss(A, np.hstack([B1, B2]), np.vstack([C1, C2]), np.block([[D11, D12], [D21, D22]]))
    K = h.controller
    Kc = control.ss(K.A, K.B, K.C, K.D)
    lft = P.lft(Kc)
    f = np.geomspace(0.05, 500, 60)
    H_lft = np.array([lft(2j * np.pi * x) for x in f])
    ws = weighted_system(closed_loop(full, K, 1, 1), spec, 1, 1)
    H_ours = ws.freqresp(f)
    assert np.allclose(H_ours, H_lft, rtol=1e-6, atol=1e-9 * np.abs(H_lft).max())
    zero = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)), plant.sensors,
                      plant.actuators)
    H0 = weighted_system(closed_loop(full, zero, 1, 1), spec, 1, 1).freqresp(f)
    Wp = spec.w_performance.at(f)
    assert np.allclose(H0[:, 0, 0], Wp * full.freqresp(f)[:, 0, 0], rtol=1e-9)


def test_control_errors_are_clear(capsys):
    assert main(["control", "single-stage-viton"]) == 2
    assert "no such design spec" in capsys.readouterr().err
    assert main(["control", "single-stage-viton", "--spec", "active-platform"]) == 2
    assert "needs [[actuator]]" in capsys.readouterr().err


@pytest.mark.parametrize("make", [
    lambda: __import__("ssstack.control.structures", fromlist=["x"]).FilterController(
        ((0, 1), (1, 0), (1, 1)), 2, 2, zeros=1, poles=2, notches=(37.0,), shared=False, g0=(3.0, 5.0, 0.5),
        f_ref=10.0),
    lambda: __import__("ssstack.control.structures", fromlist=["x"]).StateSpaceController(2, 3, order=5, complex_pairs=2,
                                                                                  g0=7.0),
])
def test_controller_structures_response_equals_realization(make):
    """The CasADi-side frequency response of a parameter vector is that of its state space."""
    import casadi as ca

    ctrl = make()
    rng = np.random.default_rng(1)
    x = ctrl.initial(rng)
    A, B, C, D = ctrl.realization(x)
    assert A.shape[0] == ctrl.order and np.all(np.linalg.eigvals(A).real < 0)
    K = Controller(A, B, C, D, tuple("ab"[:B.shape[1]]), tuple("xyz"[:C.shape[0]]))
    f = np.geomspace(0.1, 1000, 30)
    ref = K.response(f)
    got = np.array([np.array(ctrl.response(list(x), 2 * np.pi * fk)[0], float)
                    + 1j * np.array(ctrl.response(list(x), 2 * np.pi * fk)[1], float) for fk in f])
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    # and symbolically: the same numbers through CasADi
    X = ca.SX.sym("x", ctrl.n_params)
    re, im = ctrl.response(X, 2 * np.pi * f[7])
    fun = ca.Function("k", [X], [ca.vertcat(*[ca.horzcat(*r) for r in re]), ca.vertcat(*[ca.horzcat(*r) for r in im])])
    kr, ki = fun(x)
    assert np.allclose(np.array(kr) + 1j * np.array(ki), ref[7], rtol=1e-9, atol=1e-12 * np.abs(ref).max())


@pytest.mark.parametrize("notches, shared, pairs, extra", [((), True, 0, 0), ((23.0,), False, 2, 2), ((), False, 2, 3)])
def test_state_space_warm_start_is_the_filter_controller(notches, shared, pairs, extra):
    """A filter design put in the modal state-space form has the same response, also with
    repeated poles (a shared filter) and with states added beyond the filters' order."""
    from ssstack.control.structures import FilterController, StateSpaceController, state_space_parameters

    fc = FilterController(((0, 0), (1, 1), (2, 1)), 3, 2, zeros=1, poles=2, notches=notches, shared=shared,
                          g0=(3.0, 0.5, 2.0), f_ref=10.0)
    rng = np.random.default_rng(4)
    xf = fc.initial(rng)
    A, B, C, D = fc.realization(xf)
    lam = np.linalg.eigvals(A)
    n_pairs = int(np.sum(lam.imag > 0))
    assert n_pairs > 0 or not notches
    ss = StateSpaceController(3, 2, order=fc.order + extra, complex_pairs=n_pairs + pairs // 2, g0=7.0, f_max=1e5)
    x = state_space_parameters(ss, A, B, C, D, rng)
    f = np.geomspace(0.05, 3000, 80)
    ref = Controller(A, B, C, D, (), ()).response(f)
    got = Controller(*ss.realization(x), (), ()).response(f)
    assert np.allclose(got, ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    with pytest.raises(ValueError, match="structure allows"):
        state_space_parameters(StateSpaceController(3, 2, order=max(fc.order - 1, 1)), A, B, C, D)


def test_state_space_design_starts_from_filters_and_stays_stable():
    """A MIMO state-space design (2 sensors x 2 actuators, order 4) on the 40 m stack: it starts
    from the per-loop filter design in modal form, every accepted round is stable on the full
    model, and the result is at least as good as the start."""
    import dataclasses

    from ssstack.control.design import design
    from ssstack.control.spec import bundled_spec
    from ssstack.io.examples import load

    spec = dataclasses.replace(bundled_spec("active-40m"), structure="state-space", initial="filters",
                               controller_order=4, starts=1, rounds=2)
    res = design(load("active-40m"), spec)
    d = res.to_json()
    assert d["structure"] == "state-space" and d["controller_order"] == 4
    assert d["stable_on_full_model"] is True
    poles = res.closed_loop.poles()
    assert np.all(poles[np.isfinite(poles)].real < 0)
    # the flag and max_pole_real are computed from this closed loop's poles
    assert d["max_pole_real"] == pytest.approx(float(poles[np.isfinite(poles)].real.max()), rel=1e-6)
    from ssstack.control.design import design_plants
    red = design_plants(load("active-40m"), spec)[2]
    rp = closed_loop(red, res.controller, res.plant.n_w, res.plant.n_z).poles()
    assert d["stable_on_reduced_model"] is bool(np.all(rp[np.isfinite(rp)].real < 0))
    assert np.isfinite(d["warm_start_gamma_grid"])
    assert d["gamma_grid_reduced"] <= d["warm_start_gamma_grid"] * (1 + 1e-9)
    assert d["gamma"] <= d["warm_start_gamma"] * (1 + 1e-9)        # and never worse on the full model
    K = res.controller
    assert np.all(np.linalg.eigvals(K.A).real < 0)


def test_gauss_newton_hessian_is_the_residuals_jacobian_product():
    """Every requirement of a state-space round is |r(x)|^2 <= b: the residuals' squared norms
    are the constraints, their analytic Jacobians match finite differences, IPOPT's constraint
    Jacobian (2 J^T r) is CasADi's AD of the constraints, and its Hessian is
    2 sum_j lambda_j J_j^T J_j over the cut and rms requirements (assembled here independently)."""
    import casadi as ca
    import dataclasses

    from ssstack.control.design import design_plants
    from ssstack.control.metrics import smax
    from ssstack.control.nlp import constraint_function, derivative_functions, frequency_data
    from ssstack.control.starts import state_space_for

    stack = _two_bodies()
    spec = spec_from_dict({"plant": {"disturbances": ["z_g"], "performance": ["z_top"], "sensors": ["geo", "rel_g"],
                                     "actuators": ["a_gnd", "a_mid"], "order": 0},
                           "controller": {"structure": "state-space", "order": 3, "initial": "random"},
                           "weights": {"performance": {"poles": ["20 Hz"], "highpass": ["0.1 Hz"]},
                                       "effort": 1e-4, "noise": 0.1},
                           "requirements": {"frequencies": {"min": "1 Hz", "max": "100 Hz", "points": 20},
                                            "force_rms": True, "rolloff": 0.5}}, "small")
    spec = dataclasses.replace(spec, noise_rms=1e-6)
    plant, full, red, _ = design_plants(stack, spec)
    nz, nw, ny, nu = plant.n_z, plant.n_w, len(plant.sensors), len(plant.actuators)
    f = np.geomspace(spec.f_min, spec.f_max, spec.points)
    P = red.freqresp(f)
    ctrl = state_space_for(spec, plant, P, f)
    data = frequency_data(P, f, spec, plant, smax(P[:, :nz, :nw]))
    rng = np.random.default_rng(3)
    n_cuts, n = 2, ctrl.n_params
    F = constraint_function(ctrl, nw, nu, nz, ny, spec, n_cuts, gauss_newton=("cuts", "rms"))
    cuts = rng.normal(size=(F.size1_in(3), len(f)))
    lo, hi = ctrl.bounds()
    x = np.clip(ctrl.initial(rng), lo, hi)
    t = 0.3
    sizes = {"M": nz + nu, "S": ny, "T": nz, "L": ny}
    rows = [4 * r + k for r in range(n_cuts) for k, name in enumerate("MSTL") for _ in range(2 * sizes[name])]
    rms_rows = [i for i in range(nu) for _ in range(2 * (nw + ny))] + [nu + k for k in range(nz)
                                                                       for _ in range(2 * ny)]
    limits = plant.force_limits()
    assert np.isfinite(limits).sum() == 1                 # a_mid has a limit, a_gnd none
    JT_all, JTr_all = [], []
    for j in range(len(f)):
        g, force, noise, r, rr, JT, JTr = (np.array(v) for v in F(x, t, data[:, j], cuts[:, j]))
        r, rr = r.ravel(), rr.ravel()
        sq = np.bincount(rows, r ** 2, minlength=4 * n_cuts)
        sq[0::4] -= t                                      # the weighted gain's epigraph
        assert np.allclose(g.ravel(), sq, rtol=1e-10, atol=1e-14)
        sqr = np.bincount(rms_rows, rr ** 2, minlength=nu + nz)
        assert np.allclose(sqr, np.concatenate([force.ravel(), noise.ravel()]), rtol=1e-10, atol=1e-300)
        def central(k, step, out):
            e = np.zeros(n)
            e[k] = step
            rp = np.array(F(x + e, t, data[:, j], cuts[:, j])[out]).ravel()
            rm = np.array(F(x - e, t, data[:, j], cuts[:, j])[out]).ravel()
            return (rp - rm) / (2 * step)

        for k in rng.choice(n, 6, replace=False):
            # central differences converge as h^2 until roundoff: the best of three steps
            for out, Jk in ((3, JT[k]), (4, JTr[k])):
                err = min(np.abs(central(k, h, out) - Jk).max() for h in (1e-3, 1e-4, 1e-5))
                assert err <= 1e-5 * max(np.abs(Jk).max(), 1e-300), (out, k)
        JT_all.append(JT)
        JTr_all.append(JTr)
    # IPOPT's jac_g and hess_lag at all frequencies, the rms constraints on, with g as _solve builds it
    idx = list(range(len(f)))
    n_cut_g = 4 * n_cuts * len(f)
    xt = ca.MX.sym("x", n + 1)
    G, force, noise = constraint_function(ctrl, nw, nu, nz, ny, spec, n_cuts).map(len(f))(xt[:n], xt[n], data, cuts)
    fin = np.nonzero(np.isfinite(limits))[0].tolist()
    g_expr = ca.vertcat(ca.vec(G), ca.sum2(force)[fin] / limits[fin] ** 2, ca.sum2(noise) / spec.noise_rms ** 2)
    jac, H = derivative_functions(ctrl, xt, g_expr, (nw, nu, nz, ny), spec, n_cuts, data, cuts, idx, len(f),
                                   n_cut_g, True, limits)
    xt0 = np.concatenate([x, [t]])
    g0, J0 = (np.array(ca.densify(v)) for v in jac(xt0, np.zeros(0)))
    g_ad, J_ad = (np.array(v) for v in ca.Function("ad", [xt], [g_expr, ca.jacobian(g_expr, xt)])(xt0))
    assert np.allclose(g0, g_ad, rtol=1e-12, atol=0)
    assert np.allclose(J0, J_ad, rtol=1e-8, atol=1e-10 * np.abs(J_ad).max())     # against CasADi's AD
    lam = rng.uniform(0, 1, n_cut_g + 1 + nz)
    Hn = np.array(H(xt0, np.zeros(0), 1.0, lam))
    ref = np.zeros((n, n))
    lam_c = lam[:n_cut_g].reshape(len(f), 4 * n_cuts)
    w_rms = np.zeros(nu + nz)
    w_rms[np.nonzero(np.isfinite(limits))[0]] = lam[n_cut_g] / limits[np.isfinite(limits)] ** 2
    w_rms[nu:] = lam[n_cut_g + 1:] / spec.noise_rms ** 2
    for j in range(len(f)):
        ref += 2 * (JT_all[j] * lam_c[j][rows]) @ JT_all[j].T
        ref += 2 * (JTr_all[j] * w_rms[rms_rows]) @ JTr_all[j].T
    assert np.allclose(Hn[:n, :n], np.triu(ref), rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    assert np.all(Hn[n] == 0) and np.all(Hn[:, n] == 0)
    assert np.linalg.eigvalsh(ref).min() >= -1e-9 * np.abs(ref).max()


# --- multi-model (robust) design -------------------------------------------------------------

def _one_body(sign=1.0):
    """One 10 kg block on four constant springs (lightly damped: zeta about 0.01 in z), a force
    actuator from the ground along ``sign`` z and a collocated geophone."""
    J = ((0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1))
    b = Body("b", 10.0, (0, 0, 0.1), J)
    ax = (Axis(2e4, 5.0), Axis(2e4, 5.0), Axis(1e5, 8.0))
    springs = tuple(Spring(f"s{i}", "ground", "b", (x, y, 0), (x, y, 0), ax)
                    for i, (x, y) in enumerate(((0.1, 0.1), (-0.1, 0.1), (-0.1, -0.1), (0.1, -0.1))))
    return Stack("one", (b,), springs, (GroundMotion("z_g", "z"),),
                 (Sensor("z_b", "b", "point", (0, 0, 0.1), (0, 0, 1)),), (), (0, 0, 0),
                 actuators=(Actuator("a", "ground", "b", (0, 0, 0.1), (0, 0, sign)),),
                 control_sensors=(ControlSensor("geo", "b", (0, 0, 0.1), (0, 0, 1), "velocity", None,
                                                NoiseASD(1e-9, 1.0)),))


_ONE_SPEC = {"plant": {"order": 0},
             "controller": {"loops": [["geo", "a"]], "zeros": 1, "poles": 2, "restarts": 6},
             "weights": {"performance": {"poles": ["20 Hz"], "highpass": ["0.1 Hz"]}, "effort": 1e-5, "noise": 1e-2},
             "requirements": {"frequencies": {"min": "0.1 Hz", "max": "300 Hz", "points": 60}, "peak_below": "30 Hz",
                              "force_rms": False, "rolloff": 0.5}}


def test_robust_design_holds_where_the_nominal_one_goes_unstable():
    """The second model is the first with its actuator's sign reversed. The nominal design
    damps the block by velocity feedback (it lowers gamma well below the open loop's), which on
    the reversed actuator is negative damping larger than the springs' own, so it is unstable
    there (a pole in the right half plane, asserted); the design on both models must be stable
    on both full models. Its gamma over the set is the largest of the two models' gammas, each
    computed here independently from its own closed loop."""
    from ssstack.control.design import design
    from ssstack.control.loops import stability
    from ssstack.control.metrics import weighted_hinf

    spec = spec_from_dict(_ONE_SPEC, "one")
    nominal, flipped = _one_body(), _one_body(-1.0)
    nom = design(nominal, spec, verify_points=300)
    p_flip = control_plant(flipped)
    zero = Controller(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)), ("geo",), ("a",))
    open_gamma = weighted_hinf(closed_loop(p_flip.realize(), zero, 1, 1), spec, p_flip)
    assert nom.stable_on_full_model and nom.gamma_full < 0.5 * open_gamma
    assert not stability(closed_loop(p_flip.realize(), nom.controller, 1, 1))[0]
    rob = design(nominal, spec, variants=[("flipped", flipped)], verify_points=300)
    d = rob.to_json()
    assert [v["name"] for v in d["variants"]] == ["nominal", "flipped"]
    assert all(v["stable"] for v in d["variants"]) and d["stable_on_all_variants"]
    gammas = []
    for st in (nominal, flipped):
        p = control_plant(st)
        cl = closed_loop(p.realize(), rob.controller, 1, 1)
        assert stability(cl)[0]
        gammas.append(weighted_hinf(cl, spec, p))
    assert d["gamma"] == pytest.approx(max(gammas), rel=1e-6)
    assert d["worst_variant"] == ("nominal", "flipped")[int(np.argmax(gammas))]
    assert d["gamma_nominal"] == pytest.approx(gammas[0], rel=1e-6)
    for v, g in zip(d["variants"], gammas):
        assert v["gamma"] == pytest.approx(g, rel=1e-6)


def test_variant_spec_records_and_errors():
    base = {"controller": {"loops": [["a", "b"]]}}
    spec = spec_from_dict({**base, "plant": {"variant": [
        {"sweep": "pad-tolerance", "samples": 3, "seed": 5}, {"stack": "x.toml", "name": "x"},
        {"scale": {"spring[pad11].kz.scale": 1.1}}]}}, "s.toml", "/d")
    v = spec.variants
    assert (v[0].name, v[0].sweep, v[0].samples, v[0].seed) == ("pad-tolerance", "pad-tolerance", 3, 5)
    assert (v[1].name, v[1].stack, v[1].directory) == ("x", "x.toml", "/d")
    assert v[2].scale == (("spring[pad11].kz.scale", 1.1),)
    bad = [({"sweep": "pad-tolerance"}, r"plant\.variant\[0\]\.samples"),
           ({"stack": "a", "bogus": 1}, r"plant\.variant\[0\]\.bogus"),
           ({}, r"plant\.variant\[0\]: expected stack"),
           ({"stack": "a", "samples": 2}, "belong to a sweep"),
           ({"sweep": "p", "samples": 0}, r"samples: expected an integer >= 1"),
           ({"scale": {"k": -1}}, r"plant\.variant\[0\]\.scale")]
    for entry, msg in bad:
        with pytest.raises(ControlSpecError, match=msg):
            spec_from_dict({**base, "plant": {"variant": [entry]}}, "s.toml")
    with pytest.raises(ControlSpecError, match="two variants named 'a'"):
        spec_from_dict({**base, "plant": {"variant": [{"stack": "a"}, {"stack": "a"}]}}, "s.toml")


def test_undamped_part_split_off_exactly_and_tolerated_in_stability():
    """A damped system plus undamped modes: the split's parts add up to it, the damped part is
    reduced by balanced truncation and the undamped part kept; a closed loop with as many
    marginal poles as the plant's undamped ones is stable, one with a pole beyond is not."""
    import scipy.linalg

    from ssstack.control.variants import UNDAMPED, loop_stability, reduced_plant, split_undamped

    rng = np.random.default_rng(7)
    n = 10
    blocks = [np.array([[-0.05 * w, w], [-w, -0.05 * w]]) for w in (1.0, 3.0, 7.0, 20.0)]
    blocks += [np.array([[0.0, w], [-w, 0.0]]) for w in (50.0,)]
    A0 = scipy.linalg.block_diag(*blocks)
    T = rng.normal(size=(n, n)) * np.logspace(-3, 3, n)[None, :]     # badly scaled coordinates
    A = T @ A0 @ np.linalg.inv(T)
    B, C, D = T @ rng.normal(size=(n, 2)), rng.normal(size=(2, n)) @ np.linalg.inv(T), rng.normal(size=(2, 2))
    sys_ = DescriptorSystem(np.eye(n), A, B, C, D)
    f = np.geomspace(0.01, 5, 50)
    damped, und = split_undamped(sys_)
    assert (damped.order, und.order) == (8, 2)
    H = sys_.freqresp(f)
    assert np.abs(damped.freqresp(f) + und.freqresp(f) - H).max() <= 1e-8 * np.abs(H).max()
    red, bound, n_und = reduced_plant(sys_, 4, "test")
    assert (red.order, n_und) == (6, 2) and bound > 0
    # the truncation's bound holds for the whole model (the undamped part is exact)
    assert np.abs(red.freqresp(f) - H).max(axis=0).max() <= bound * (1 + 1e-6)
    def with_last_pair(re):
        A1 = scipy.linalg.block_diag(A0[:8, :8], np.array([[re, 50.0], [-50.0, re]]))
        return DescriptorSystem(np.eye(n), A1, B, C, D)

    marginal = with_last_pair(0.1 * UNDAMPED * 50)      # undamped, its real part round-off above 0
    assert loop_stability(marginal, undamped=2)[0] and not loop_stability(marginal, undamped=0)[0]
    assert not loop_stability(marginal, undamped=1)[0]
    assert not loop_stability(with_last_pair(10 * UNDAMPED * 50), undamped=2)[0]     # beyond: unstable


def test_control_cli_variants_and_validation(tmp_path):
    """``[[plant.variant]]`` with a sweep file next to the spec, ``--validate N``: the contract's
    JSON keys, and fresh samples that are not the design's."""
    from ssstack.io.stackfile import dumps

    (tmp_path / "one.toml").write_text(dumps(_one_body()))
    (tmp_path / "tol.toml").write_text(
        "[sweep]\nseed = 4\n" + "".join(f'[[parameter]]\nname = "s{i}.kz"\nkey = "spring[s{i}].kz"\n'
                                        f'scale = {{ distribution = "normal", sd = 0.05 }}\n' for i in range(4)))
    lines = ['[plant]\norder = 0\n[[plant.variant]]\nsweep = "tol.toml"\nsamples = 1\n',
             '[controller]\nloops = [["geo", "a"]]\nzeros = 1\npoles = 2\nrestarts = 4\n',
             '[weights]\nperformance = { poles = ["20 Hz"], highpass = ["0.1 Hz"] }\neffort = 1e-5\nnoise = 1e-2\n',
             '[requirements]\nfrequencies = { min = "0.1 Hz", max = "300 Hz", points = 60 }\npeak_below = "30 Hz"\n'
             'force_rms = false\nrolloff = 0.5\n']
    (tmp_path / "ctl.toml").write_text("".join(lines))
    out = tmp_path / "d.json"
    assert main(["control", str(tmp_path / "one.toml"), "--spec", str(tmp_path / "ctl.toml"), "--validate", "3",
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert [v["name"] for v in d["variants"]] == ["nominal", "tol.toml[0]"]
    for v in d["variants"]:
        assert {"name", "gamma", "modulus_margin", "worst_amplification_db", "stable"} <= set(v)
        assert v["stable"] is True and v["modulus_margin"] >= 0.5 * 0.99
    assert d["worst_variant"] in ("nominal", "tol.toml[0]")
    assert d["gamma"] == max(v["gamma"] for v in d["variants"])
    val = d["validation"]
    assert {"samples", "fraction_stable", "worst_modulus_margin", "peak_reduction_db_median"} <= set(val)
    assert val["samples"] == 3 and val["seed"] == 5 and 0 <= val["fraction_stable"] <= 1


@pytest.mark.slow
def test_bundled_in_air_stack_is_the_diagnosis_of_the_air_data():
    """The robust spec's in-air stack is what ``ssstack diagnose active-40m 40m-cubes-air``
    gives now: the same internal resonances (body, direction, point), their frequency, damping
    and modal mass within 1% of the standard errors the diagnosis gives them (what the data can
    tell; a change of the solver's rounding moves them by 1e-6 of their value), and the stack is
    their extension (its rattler bodies carry the noted modal masses)."""
    import ast
    from importlib import resources

    from ssstack.diagnosis.diagnose import diagnose
    from ssstack.io.examples import load
    from ssstack.io.measured import read_measured
    from ssstack.io.stackfile import read_stack

    stack = load("active-40m")
    res = diagnose(stack, read_measured("40m-cubes-air", stack))
    bundled = read_stack(str(resources.files("ssstack").joinpath("data/specs/stacks/active-40m-in-air.toml")))
    tag = "extended: internal_resonance "
    noted = [ast.literal_eval(n[len(tag):]) for n in bundled.notes if n.startswith(tag)]
    found = [f for f in res.findings if f.cause == "internal_resonance"]
    assert [(p["body"], p["direction"]) for p in noted] == [(f.parameters["body"], f.parameters["direction"])
                                                            for f in found]
    for p, f in zip(noted, found):
        np.testing.assert_allclose(p["at_m"], f.parameters["at_m"], atol=1e-9)
        for k, se in f.uncertainties.items():
            assert abs(p[k] - f.parameters[k]) <= 0.01 * se, (f.parameters["body"], k, p[k], f.parameters[k], se)
    assert [b.mass for b in bundled.bodies if "~mode" in b.name] == [p["modal_mass_kg"] for p in noted]
    assert len(res.extended.bodies) == len(bundled.bodies) and len(res.extended.springs) == len(bundled.springs)


@pytest.mark.slow
def test_diagnosis_linked_design_is_stable_on_the_extended_stack(tmp_path):
    """``--with-diagnosis``: the design on active-40m and its in-air diagnosis (internal
    resonances at 65 and 105 Hz) is stable on the extended stack's full model; the extended
    stack is in the set with its undamped stiff-link poles kept whole."""
    out = tmp_path / "d.json"
    assert main(["control", "active-40m", "--spec", "active-40m", "--with-diagnosis", "40m-cubes-air",
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    ext = d["variants"][1]
    assert ext["name"] == "diagnosed:40m-cubes-air" and ext["stable"] is True
    assert ext["undamped_poles"] >= 0 and ext["plant_order"] > d["plant_order"]
    assert ext["modulus_margin"] >= 0.5 * 0.99 and d["peak_reduction_db"] >= 20
