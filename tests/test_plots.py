"""Mode-shape figures: the inline animation for notebooks and the scaling of the drawn shape."""

import re

import numpy as np
import pytest

from ssstack import example, modes


@pytest.fixture(scope="module")
def viton():
    st = example("single-stage-viton")
    return st, modes(st)


def test_mode_animation_html_embeds_one_period_of_frames(viton):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ssstack.app.plots import mode_animation_html

    st, m = viton
    before = plt.get_fignums()
    html = mode_animation_html((st, m), 3, frames=8, dpi=40)      # the 9.06 Hz z bounce
    assert html.lstrip().startswith("<link") and "<script" in html
    assert len(re.findall(r"frames\[\d+\] = \"data:image/png;base64,", html)) == 8
    assert plt.get_fignums() == before                             # its figure is closed
    assert "<script" in mode_animation_html(st, 0, frames=2, dpi=30)   # modes computed from the stack
    with pytest.raises(TypeError, match="Stack or a \\(Stack, Modes\\) pair"):
        mode_animation_html(m, 3)
    with pytest.raises(IndexError, match="modes 0..5"):
        mode_animation_html(st, 6)


def test_drawn_shape_is_scaled_by_its_largest_corner_displacement():
    """A yaw mode has almost no CM translation; normalising by it would blow the rotation up."""
    from ssstack.app.plots import _body_boxes, _mode_geometry

    st = example("40m-cubes")
    m = modes(st)
    size = max(max(float(np.max(s)) for _, s in _body_boxes(b)) for b in st.bodies)
    for k in (0, m.labels.index("rz yaw (horseshoe2 45%)")):
        bodies, _ = _mode_geometry(st, m, k, 0.15)
        largest = max(np.linalg.norm(D - P, axis=1).max() for boxes in bodies for P, D in boxes)
        assert largest == pytest.approx(0.15 * size, rel=1e-9)
