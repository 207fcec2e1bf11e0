"""Mass properties of solid shapes against closed forms."""

import numpy as np
import pytest

from ssstack import Body, StackError
from ssstack.model.shapes import Box, Composite, Horseshoe, mass_properties


def test_box_inertia():
    m, cm, J = mass_properties(Box((0.3, 0.2, 0.1), (1, 2, 3)), mass=12.0)
    assert m == 12.0
    np.testing.assert_allclose(cm, (1, 2, 3))
    np.testing.assert_allclose(np.diag(J), [1.0 * (0.04 + 0.01), 1.0 * (0.09 + 0.01), 1.0 * (0.09 + 0.04)])


def test_two_halves_make_one_box():
    whole = mass_properties(Box((0.4, 0.2, 0.1)), density=2700.0)
    halves = Composite(((Box((0.2, 0.2, 0.1), (-0.1, 0, 0)), 2700.0), (Box((0.2, 0.2, 0.1), (0.1, 0, 0)), 2700.0)))
    parts = mass_properties(halves)
    for a, b in zip(whole, parts):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-15)


def test_horseshoe_cm_is_off_centre():
    """Three sides of a square of side L with arms w wide, open towards +x:
    x_cm = (L - w)(w - L/2) / (L + 2(L - w))."""
    L, w, t = 11.0, 1.5, 0.75
    m, cm, J = mass_properties(Horseshoe(L, w, t, "+x"), density=1.0)
    assert m == pytest.approx(t * (L * L - (L - 2 * w) * (L - w)))
    assert cm[0] == pytest.approx((L - w) * (w - L / 2) / (L + 2 * (L - w)))
    assert cm[1] == pytest.approx(0.0, abs=1e-12) and cm[2] == pytest.approx(0.0, abs=1e-12)
    # symmetric in y: no products of inertia with y
    assert abs(J[0, 1]) < 1e-9 and abs(J[1, 2]) < 1e-9
    m2, cm2, J2 = mass_properties(Horseshoe(L, w, t, "+y"), density=1.0)
    assert cm2[1] == pytest.approx(cm[0]) and J2[0, 0] == pytest.approx(J[1, 1])


def test_body_from_shape_and_errors():
    b = Body.from_shape("hs", Horseshoe(0.2794, 0.0381, 0.01905), density=11340.0)
    assert b.mass == pytest.approx(6.2717, rel=1e-4)   # 40m example: close to Fig. 7's 6.3 kg
    with pytest.raises(StackError, match="mass or density"):
        Body.from_shape("x", Box((1, 1, 1)))
    with pytest.raises(ValueError, match="0 < width < outer/2"):
        Horseshoe(1.0, 0.6, 0.1)
