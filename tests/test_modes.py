"""Modes with DC properties, damping, labels, and the unrestrained-DOF error."""

import json

import numpy as np
import pytest

from elastomers.models import Constant, FourPole
from ssstack import Axis, Spring, Stack, UnrestrainedError, assemble, example, modes
from ssstack.app.cli import main

from conftest import box_body, sdof_stack

LBF_PER_IN = 4.4482216152605 / 0.0254
LB = 0.45359237


def test_single_stage_bounce_is_9_06_hz():
    """Seed, section 3.2: 815 lb on 4 VITON springs of 1709.1 lbf/in (DC): 9.06 Hz."""
    m = modes(example("single-stage-viton"))
    k = 4 * 1709.1 * LBF_PER_IN
    expected = np.sqrt(k / (815 * LB)) / (2 * np.pi)
    assert expected == pytest.approx(9.057, abs=5e-4)
    bounce = [f for f, lab in zip(m.frequency_hz, m.labels) if lab == "z bounce"]
    assert bounce == [pytest.approx(expected, rel=1e-10)]
    assert round(bounce[0], 2) == 9.06


def test_cli_modes_json_shows_the_bounce(capsys):
    assert main(["modes", "single-stage-viton", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out["modes"][0]) == {"frequency_hz", "damping_ratio", "label"}
    assert any(abs(r["frequency_hz"] - 9.057) < 1e-3 and r["label"] == "z bounce" for r in out["modes"])


def test_viscous_damping_ratio_is_c_over_2_sqrt_km():
    m_, k, c = 10.0, 1e4, 25.0
    md = modes(sdof_stack(m_, k, cz=c))
    i = md.labels.index("z bounce")
    zeta = c / (2 * np.sqrt(k * m_))
    assert md.damping_ratio[i] == pytest.approx(zeta, rel=1e-10)
    # |s| of the damped pair is the undamped natural frequency
    assert md.frequency_hz[i] == pytest.approx(np.sqrt(k / m_) / (2 * np.pi), rel=1e-10)


def test_loss_factor_damping_ratio():
    """s^2 = -w0^2 (1 + i eta): zeta = sin(atan(eta)/2), about eta/2."""
    eta = 0.2
    md = modes(sdof_stack(eta=eta))
    i = md.labels.index("z bounce")
    assert md.damping_ratio[i] == pytest.approx(np.sin(np.arctan(eta) / 2), rel=1e-10)


def test_shapes_are_mass_normalised():
    st = example("40m-cubes")
    md = modes(st)
    M = assemble(st).M
    np.testing.assert_allclose(md.shapes.T @ M @ md.shapes, np.eye(len(md)), atol=1e-10)
    assert np.all(np.diff(md.frequency_hz) >= 0)
    assert any("rocking" in lab for lab in md.labels)


def test_undamped_modes_solve_the_eigenproblem():
    st = example("mit-stack-a")
    md = modes(st)
    asm = assemble(st)
    K = asm.dc_stiffness().real
    w2 = (2 * np.pi * md.frequency_hz) ** 2
    r = K @ md.shapes - asm.M @ md.shapes * w2
    assert np.abs(r).max() < 1e-8 * np.abs(K).max()


def test_resonance_stiffness_is_a_fixed_point():
    """A mass on four-pole pads: at the converged mode, (2 pi f)^2 m = Re k(i 2 pi f)."""
    m_ = 6.3
    fp = FourPole(2.17e5 / 4, 2.52e5 / 4, 75.0 / 4)
    st = sdof_stack(m_)
    springs = tuple(Spring(s.name, s.body_a, s.body_b, s.point_a, s.point_b,
                           (s.axes[0], s.axes[1], Axis(fp))) for s in st.springs)
    from dataclasses import replace
    st = replace(st, springs=springs)
    md = modes(st, stiffness_at="resonance")
    i = md.labels.index("z bounce")
    f = md.frequency_hz[i]
    k = 4 * fp.at(f)
    assert (2 * np.pi * f) ** 2 * m_ == pytest.approx(k.real, rel=1e-8)
    lam = k / m_
    assert md.damping_ratio[i] == pytest.approx(-(1j * np.sqrt(lam)).real / abs(np.sqrt(lam)), rel=1e-6)
    # at DC the four-pole is k1 alone, undamped
    md0 = modes(st)
    assert md0.frequency_hz[md0.labels.index("z bounce")] == pytest.approx(
        np.sqrt(2.17e5 / m_) / (2 * np.pi), rel=1e-10)


def test_unrestrained_body_is_named():
    body = box_body("loose", 2.0, (0, 0, 0))
    s = Spring("only", "ground", "loose", (0, 0, 0), (0, 0, 0),
               (Axis(Constant(1e3)), Axis(Constant(1e3)), Axis(Constant(1e3))))
    st = Stack("free", (body,), (s,))
    with pytest.raises(UnrestrainedError, match=r"body 'loose' is unrestrained in 'r[xyz]'"):
        modes(st)


def test_unrestrained_dof_in_a_chain_is_named():
    st = example("40m-cubes")
    from dataclasses import replace
    # remove the x and y stiffness of every pad: the stack is free to slide in x and y
    springs = tuple(replace(s, axes=(Axis(Constant(0.0)), Axis(Constant(0.0)), s.axes[2])) for s in st.springs)
    with pytest.raises(UnrestrainedError, match=r"is unrestrained in '(x|y|rz)'"):
        modes(replace(st, springs=springs))
