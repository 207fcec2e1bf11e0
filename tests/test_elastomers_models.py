"""Stiffness models: four-pole limits, tables, the VITON Table 1 of the seed."""

import numpy as np
import pytest

from elastomers import Constant, FourPole, FrequencyTable, VITON_AXIAL_K0, VITON_SHEAR_K0, viton_table
from elastomers.serialize import model_from_dict


def test_four_pole_limits_and_passivity():
    fp = FourPole(2.17e5, 2.52e5, 75.0)   # 40 m report Fig. 7(a), CGS -> SI
    assert fp.k(0) == pytest.approx(2.17e5)
    assert fp.k(1e12j).real == pytest.approx(2.17e5 + 2.52e5, rel=1e-6)
    f = np.logspace(-4, 7, 500)
    assert np.all(fp.at(f).imag > 0)
    # Maxwell branch: loss peaks at the corner k2/(2 pi c)
    fc = fp.corner_hz
    assert fc == pytest.approx(2.52e5 / (2 * np.pi * 75.0))
    branch = fp.at(f) - fp.k1
    assert f[np.argmax(branch.imag)] == pytest.approx(fc, rel=0.03)
    # low-frequency limit: k1 + c s
    s = 2j * np.pi * 1e-3
    assert fp.k(s) == pytest.approx(fp.k1 + fp.c * s, rel=1e-9)


def test_four_pole_validation():
    with pytest.raises(ValueError, match="k2 > 0"):
        FourPole(1.0, -1.0, 1.0)


def test_table_interpolates_linearly_and_holds_the_last_row():
    t = FrequencyTable((0.0, 10.0, 20.0), (1.0, 3.0, 5.0), (0.0, 1.0, 1.0))
    assert t.at(5.0) == pytest.approx(2.0 + 0.5j)
    assert t.at(15.0) == pytest.approx(4.0 + 1.0j)
    assert t.at(1e4) == pytest.approx(5.0 + 1.0j)
    assert t.dc() == 1.0
    assert t.at(-5.0) == pytest.approx(np.conj(t.at(5.0)))


def test_viton_table1_as_printed():
    """isolation-stack-modeling.txt Table 1, K0 = 1709.1 and 284.9 lbf/in."""
    assert VITON_AXIAL_K0 == pytest.approx(1709.1 * 175.126835, rel=1e-8)
    assert VITON_SHEAR_K0 / VITON_AXIAL_K0 == pytest.approx(284.9 / 1709.1)
    t = viton_table(1.0)
    assert t.at(100.0) == pytest.approx(2.254 + 1.633j)
    assert t.at(300.0) == pytest.approx(4.726 + 1.633j)
    assert t.at(1.0) == pytest.approx(0.99108 + 0.132j)
    assert t.dc() == 1.0


@pytest.mark.parametrize("model", [Constant(3.0), Constant(2 + 1j), FourPole(1, 2, 3),
                                   FrequencyTable((0.0, 1.0), (1.0, 2.0), (0.0, 0.5))])
def test_models_round_trip_through_dicts(model):
    assert model_from_dict(model.to_dict()) == model
    assert model.scaled(2.0).at(0.7) == pytest.approx(2 * model.at(0.7))


def test_every_model_kind_round_trips_and_bad_descriptions_name_the_key():
    """elastomers.serialize is the one parser (stack files use it with their own units)."""
    from elastomers.fractional import FractionalZener
    from elastomers.models import DampingScaled
    from elastomers.rational import RationalStiffness
    from elastomers.serialize import MODEL_KINDS, ModelSpecError, model_to_dict

    for model in (FractionalZener(1.0, 6.0, 1e-3, 0.45), DampingScaled(FourPole(1, 2, 3), 2.0),
                  RationalStiffness(1.0, 0.1, (-1 + 2j, -1 - 2j, -3), (1 + 1j, 1 - 1j, 2))):
        assert model_from_dict(model.to_dict()) == model
    assert model_from_dict({"model": "viton-table1", "K0": 2.0}) == viton_table(2.0)
    assert model_to_dict(Constant(3.0), bare_constants=True) == 3.0
    assert model_to_dict(Constant(3.0)) == {"model": "constant", "re": 3.0}
    assert list(MODEL_KINDS)[0] == "constant"
    for d, key, msg in [({"model": "four-pole", "k1": 1, "k2": 2}, "c", "missing"),
                        ({"model": "four-pole", "k1": 1, "k2": 2, "cc": 3}, "cc", "did you mean 'c'"),
                        ({"model": "spring"}, "model", "unknown model 'spring'"),
                        ({"model": "constant", "re": "3 N/m"}, "re", "expected a number"),
                        ({"model": "four-pole", "k1": 1, "k2": -2, "c": 3}, "", "k2 > 0"),
                        ({"model": "damping-scaled", "factor": 2.0, "base": {"model": "constant"}}, "base.re",
                         "missing")]:
        with pytest.raises(ModelSpecError, match=msg) as info:
            model_from_dict(d)
        assert info.value.key == key
