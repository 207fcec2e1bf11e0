"""One restraint and stability check for every solve: modes, the direct solve (frf, noise, sigma,
diagnose), the sweep's batched solve. Bad stacks are refused with one line naming the body and DOF;
non-finite results are errors, never output."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from elastomers.models import Constant, FrequencyTable
from ssstack import UnrestrainedError, example, frequency_response, modes
from ssstack.app.cli import main
from ssstack.model.errors import NonFiniteError, SsstackError, UnstableError
from ssstack.frequency.noise import noise_budget
from ssstack.frequency.restraint import check_stack
from ssstack.io.stackfile import read_stack
from ssstack.studies.sweep import batched_frf, evaluate_chunk
from strategies import stacks

SQUARE = [(0.2, 0.2), (-0.2, 0.2), (-0.2, -0.2), (0.2, -0.2)]


def _pads(points, lower="ground", upper="table", k="k = [1000, 1000, 5000]"):
    return "".join(f'\n[[spring]]\nname = "p{i}"\nbetween = ["{lower}", "{upper}"]\nat = [{x}, {y}, 0.0]\n{k}\n'
                   for i, (x, y) in enumerate(points, 1))


def _toml(name, pads, mass="10", extra=""):
    return (f'[stack]\nname = "{name}"\ntfs = ["z_top/z_g"]\n\n[[body]]\nname = "table"\nmass = {mass}\n'
            'cm = [0, 0, 0.1]\ninertia = [0.5, 0.5, 0.8]\n' + extra + pads +
            '\n[[excitation]]\nname = "z_g"\nground = "z"\n\n[[excitation]]\nname = "x_g"\nground = "x"\n'
            '\n[[sensor]]\nname = "z_top"\nbody = "table"\ndof = "z"\n')


LOOSE = '\n[[body]]\nname = "loose"\nmass = 5\ncm = [0, 0, 0.5]\ninertia = [0.2, 0.2, 0.3]\n'
TOP = '\n[[body]]\nname = "top"\nmass = 5\ncm = [0, 0, 0.5]\ninertia = [0.2, 0.2, 0.3]\n'

#: name -> (file text, error class, what the one line must say)
BAD = {
    "nosprings": (_toml("nosprings", _pads(SQUARE), extra=LOOSE), UnrestrainedError,
                  r"body 'loose' is unrestrained in 'x', 'y', 'z', 'rx', 'ry', 'rz' \(no spring is attached to it\)"),
    "collinear": (_toml("collinear", _pads([(-0.2, 0.1), (0.0, 0.1), (0.2, 0.1)])), UnrestrainedError,
                  r"body 'table' is free to rotate about the line through \(0, 0\.1, 0\) along \(1, 0, 0\)"),
    "onepoint": (_toml("onepoint", _pads([(0.1, 0.1)] * 3)), UnrestrainedError,
                 r"body 'table' is free to rotate about the point \(0\.1, 0\.1, 0\) in every direction"),
    "floating": (_toml("floating", _pads(SQUARE, "table", "top"), extra=TOP), UnrestrainedError,
                 "no spring joins the stack to ground: it floats freely"),
    "negative": (_toml("negative", _pads(SQUARE, k="k = [1000, 1000, -5000]")), UnstableError,
                 r"unstable: negative stiffness in body 'table' 'z'"),
    "negdamp": (_toml("negdamp", _pads(SQUARE, k="kx = 1000\nky = 1000\nkz = { re = 5000, im = -500 }")),
                UnstableError, r"unstable: spring 'p1' axis z has a negative DC loss Im K = -500"),
    "heavy": (_toml("heavy", _pads(SQUARE), mass="1e308"), NonFiniteError,
              r"body 'table': its mass or inertia \(1e\+308\) .* overflows double precision"),
}


def _write(tmp_path, name):
    p = tmp_path / f"{name}.toml"
    p.write_text(BAD[name][0])
    return p


@pytest.mark.parametrize("name", sorted(BAD))
@pytest.mark.parametrize("command", [["frf"], ["noise"], ["sigma", "--inputs", "z_g", "--outputs", "z_top"],
                                     ["modes"]])
def test_cli_refuses_a_bad_stack_in_one_line(tmp_path, capsys, name, command):
    if name == "heavy" and command == ["modes"]:
        pytest.skip("modes has no frequency grid: tested below")
    path = _write(tmp_path, name)
    rc = main([command[0], str(path), *command[1:]])
    out, err = capsys.readouterr()
    assert rc == 2 and out == ""
    lines = err.strip().splitlines()
    # one line naming the stack file (issue #16, item 7) and the stack
    assert len(lines) == 1 and lines[0].startswith(f"ssstack: error: {path}: stack '{name}': "), lines
    import re
    assert re.search(BAD[name][2], lines[0]), lines[0]


def test_the_same_stacks_in_python(tmp_path):
    f = np.geomspace(1, 100, 7)
    for name, (_, cls, msg) in BAD.items():
        stack = read_stack(_write(tmp_path, name))
        with pytest.raises(cls, match=msg):
            frequency_response(stack, f)
        with pytest.raises(cls, match=msg):
            batched_frf([stack], f)                           # the sweep's batched direct solve
        if name != "floating":                                # no ground excitation to budget
            with pytest.raises(cls, match=msg):
                noise_budget(stack, f / 10)             # NLNM: below 10 Hz
        if name == "heavy":
            with pytest.raises(NonFiniteError, match="finite eigenvalues"):
                modes(stack)
        else:
            with pytest.raises(cls, match=msg):
                modes(stack)
            with pytest.raises(cls, match=msg):
                check_stack(stack)


def test_sweep_refuses_a_variant_that_frees_a_body():
    import tomllib
    data = tomllib.loads(_toml("sq", _pads(SQUARE)))
    metrics = ({"name": "w", "kind": "worst_case", "inputs": ["z_g"], "outputs": ["z_top"]},)
    # a variant that moves every pad to one point: the table is free to rotate about it
    par = dataclasses.make_dataclass("P", ["name", "key", "how"])(
        "at", [f"spring[p{i}].at[{j}]" for i in range(1, 5) for j in (0, 1)], "set")
    f = np.geomspace(1, 100, 5)
    ok = evaluate_chunk(data, (par,), metrics, f, [{"at": None}])
    assert ok[0]["w"] > 0
    with pytest.raises(UnrestrainedError, match=r"stack 'sq': body 'table' is free to rotate about the point "
                                                r"\(0\.1, 0\.1, 0\)"):
        evaluate_chunk(data, (par,), metrics, f, [{"at": None}, {"at": 0.1}])
    with pytest.raises(UnrestrainedError, match=r"free to rotate about the point"):
        evaluate_chunk(data, (par,), ({"name": "m", "kind": "mode_frequency", "index": 0},), f, [{"at": 0.1}])


def test_diagnose_refuses_an_unrestrained_stack(tmp_path):
    from ssstack.diagnosis import synthetic as syn
    from ssstack.diagnosis.diagnose import diagnose
    good = example("single-stage-viton")
    data = syn.measure(good, ["z_cm/z_g"], np.geomspace(1, 100, 40), noise=0.01, rng=1)
    s0 = good.springs[0]
    free = dataclasses.replace(good, springs=tuple(dataclasses.replace(s, point_a=s0.point_a, point_b=s0.point_b)
                                                   for s in good.springs))
    with pytest.raises(UnrestrainedError, match="free to rotate about the point"):
        diagnose(free, data, max_findings=1)


def test_a_nonfinite_response_is_an_error_not_output(tmp_path, capsys, monkeypatch):
    # 1e308 kg far below its mode is a finite, correct answer; a NaN from the solve is an error
    heavy = read_stack(_write(tmp_path, "heavy"))
    assert np.all(np.isfinite(frequency_response(heavy, [1e-3, 1e-2]).values))
    import ssstack.frequency.solve as solve

    real = solve.solve_dofs_batch          # the one direct solve (single stacks are a batch of one)

    def poisoned(asms, f, method="auto"):
        X = [x.copy() for x in real(asms, f, method)]
        for x in X:
            x[1] = np.nan
        return X
    monkeypatch.setattr(solve, "solve_dofs_batch", poisoned)
    f = [1.0, 2.0, 3.0]
    with pytest.raises(NonFiniteError, match=r"stack 'sdof'?.*non-finite responses at 2 Hz|non-finite responses at 2 Hz"):
        frequency_response(example("single-stage-viton"), f)
    out = tmp_path / "h.csv"
    rc = main(["frf", "single-stage-viton", "--fmin", "1", "--fmax", "3", "--n", "3", "--out", str(out)])
    cap = capsys.readouterr()
    assert rc == 2 and not out.exists() and "nan" not in cap.out
    assert cap.err.strip() == ("ssstack: error: stack 'single-stage-viton': the direct solve gives non-finite "
                               "responses at 1.73205 Hz (masses, inertias or stiffnesses beyond double precision?)")


def test_negative_loss_of_a_frequency_dependent_model_is_refused():
    st_ = example("single-stage-viton")
    bad = FrequencyTable((0.0, 10.0, 100.0), (1e4, 1e4, 1e4), (0.0, 500.0, -500.0))
    s = st_.springs[0]
    st2 = st_.with_spring(s.name, axes=(s.axes[0], s.axes[1], dataclasses.replace(s.axes[2], stiffness=bad)))
    frequency_response(st2, [1.0, 10.0])           # passive there
    with pytest.raises(UnstableError, match=rf"spring\(s\) '{s.name}' has a negative loss .* at 100 Hz"):
        frequency_response(st2, [10.0, 100.0])


def test_restrained_stacks_of_very_different_scales_pass():
    # the null-space test is relative to the stack's own stiffness (unit diagonal), not to masses
    base = read_stack_text(_toml("good", _pads(SQUARE)))
    for m, k in ((1e6, 1e-3), (1e-3, 1e9), (1e300, 1.0)):
        springs = tuple(dataclasses.replace(s, axes=tuple(dataclasses.replace(a, stiffness=Constant(
            a.stiffness.dc() * k)) for a in s.axes)) for s in base.springs)
        bodies = tuple(dataclasses.replace(b, mass=b.mass * m, inertia=tuple(tuple(c * m for c in r)
                                                                              for r in b.inertia))
                       for b in base.bodies)
        check_stack(dataclasses.replace(base, springs=springs, bodies=bodies))
    coll = read_stack_text(BAD["collinear"][0])
    for k in (1e-9, 1e9):
        springs = tuple(dataclasses.replace(s, axes=tuple(dataclasses.replace(a, stiffness=Constant(
            a.stiffness.dc() * k)) for a in s.axes)) for s in coll.springs)
        with pytest.raises(UnrestrainedError, match="free to rotate about the line"):
            check_stack(dataclasses.replace(coll, springs=springs))


def read_stack_text(text):
    import tomllib

    from ssstack.io.stackfile import stack_from_dict
    return stack_from_dict(tomllib.loads(text), "<test>")


def test_bundled_examples_pass():
    for name in ("single-stage-viton", "mit-stack-a", "40m-cubes", "40m-cars", "active-40m", "active-platform"):
        check_stack(example(name))


@settings(max_examples=40, deadline=None)
@given(stacks(max_bodies=4, nodes=True), st.data())
def test_random_restrained_stacks_pass_and_a_body_without_springs_is_named(stack, data):
    check_stack(stack)
    assert np.all(np.isfinite(frequency_response(stack, [0.5, 5.0, 50.0]).values))
    victim = data.draw(st.sampled_from([b.name for b in stack.bodies]))
    springs = tuple(s for s in stack.springs if victim not in (s.body_a, s.body_b))
    # a node left hanging from the removed springs only is fine: its springs to ground remain
    cut = dataclasses.replace(stack, springs=springs)
    with pytest.raises(UnrestrainedError, match=rf"body '{victim}' is unrestrained in 'x', 'y', 'z', 'rx', 'ry', "
                                                r"'rz' \(no spring is attached to it\)"):
        check_stack(cut)
    with pytest.raises(UnrestrainedError, match=rf"body '{victim}'"):
        frequency_response(cut, [1.0])
    with pytest.raises(SsstackError, match=rf"body '{victim}'"):
        modes(cut)
