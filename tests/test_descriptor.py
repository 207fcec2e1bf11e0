"""DescriptorSystem: closed forms, interconnection, python-control, files."""

import numpy as np
import pytest

from reduction.descriptor import DescriptorSystem


def sdof(m=2.0, c=3.0, k=50.0):
    """m x'' + c x' + k x = u, y = x, as E x' = A x + B u with E = diag(1, m)."""
    return DescriptorSystem(np.diag([1.0, m]), [[0, 1], [-k, -c]], [[0], [1]], [[1, 0]], [[0]],
                            ["x", "v"], ["u"], ["y"])


def test_frequency_response_and_poles_of_a_sdof():
    m, c, k = 2.0, 3.0, 50.0
    sys_ = sdof(m, c, k)
    f = np.logspace(-2, 2, 200)
    s = 2j * np.pi * f
    np.testing.assert_allclose(sys_.freqresp(f)[:, 0, 0], 1 / (m * s * s + c * s + k), rtol=1e-13)
    np.testing.assert_allclose(sorted(sys_.poles(), key=lambda z: z.imag),
                               sorted(np.roots([m, c, k]), key=lambda z: z.imag), rtol=1e-12)
    assert sys_.is_stable()
    assert sys_.dc_gain()[0, 0] == pytest.approx(1 / k)


def test_series_and_feedback():
    plant = sdof()
    gain = DescriptorSystem(np.zeros((0, 0)), np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), [[20.0]])
    f = np.logspace(-1, 1.5, 80)
    P = plant.freqresp(f)[:, 0, 0]
    np.testing.assert_allclose(plant.series(gain).freqresp(f)[:, 0, 0], 20 * P, rtol=1e-12)
    cl = plant.feedback(gain)
    np.testing.assert_allclose(cl.freqresp(f)[:, 0, 0], P / (1 + 20 * P), rtol=1e-11)
    # feedback adds stiffness 20: the closed loop poles are those of m s^2 + c s + (k + 20)
    np.testing.assert_allclose(sorted(cl.poles(), key=lambda z: z.imag),
                               sorted(np.roots([2.0, 3.0, 70.0]), key=lambda z: z.imag), rtol=1e-10)
    # dynamic controller with feedthrough on both sides
    ctrl = DescriptorSystem([[1.0]], [[-5.0]], [[1.0]], [[2.0]], [[0.5]])
    plant_d = DescriptorSystem(plant.E, plant.A, plant.B, plant.C, [[0.1]])
    K = ctrl.freqresp(f)[:, 0, 0]
    Pd = plant_d.freqresp(f)[:, 0, 0]
    np.testing.assert_allclose(plant_d.feedback(ctrl, sign=-1).freqresp(f)[:, 0, 0], Pd / (1 + K * Pd), rtol=1e-10)


def test_select_by_name_and_errors():
    sys_ = DescriptorSystem(np.eye(2), -np.eye(2), np.eye(2), np.eye(2), np.zeros((2, 2)),
                            ["a", "b"], ["u1", "u2"], ["y1", "y2"])
    sub = sys_.select(inputs="u2", outputs=["y2"])
    assert sub.shape == (1, 1) and sub.inputs == ("u2",)
    with pytest.raises(KeyError, match="no input 'u3'"):
        sys_.select(inputs="u3")
    with pytest.raises(ValueError, match="B must have shape"):
        DescriptorSystem(np.eye(2), np.eye(2), np.eye(3), np.eye(2), np.zeros((2, 2)))
    with pytest.raises(ValueError, match="must be finite"):
        DescriptorSystem(np.eye(1), [[np.nan]], [[1]], [[1]], [[0]])


def test_control_round_trip():
    import control
    sys_ = sdof()
    ss = sys_.to_control()
    back = DescriptorSystem.from_control(ss)
    f = np.logspace(-1, 1, 30)
    np.testing.assert_allclose(back.freqresp(f), sys_.freqresp(f), rtol=1e-12)
    assert back.states == ("x", "v") and back.outputs == ("y",)
    r = control.frequency_response(ss, 2 * np.pi * f)
    np.testing.assert_allclose(np.asarray(r.frdata)[0, 0], sys_.freqresp(f)[:, 0, 0], rtol=1e-12)


def test_npz_round_trip_has_no_pickle(tmp_path):
    sys_ = sdof()
    p = tmp_path / "s.npz"
    sys_.to_npz(p)
    z = np.load(p, allow_pickle=False)
    assert set(z.files) >= {"E", "A", "B", "C", "D", "states", "inputs", "outputs"}
    back = DescriptorSystem.from_npz(p)
    np.testing.assert_array_equal(back.A, sys_.A)
    assert back.states == sys_.states
