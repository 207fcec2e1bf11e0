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
    from ssstack.app.mode_plots import _body_boxes, _mode_geometry

    st = example("40m-cubes")
    m = modes(st)
    size = max(max(float(np.max(s)) for _, s in _body_boxes(b)) for b in st.bodies)
    for k in (0, m.labels.index("rz yaw (horseshoe2 45%)")):
        bodies, _, drawn = _mode_geometry(st, m, k, 0.15)
        largest = max(np.linalg.norm(D - P, axis=1).max() for boxes in bodies for P, D, _ in boxes)
        assert largest == pytest.approx(0.15 * size, rel=1e-9) == pytest.approx(drawn, rel=1e-9)


def test_mode_shape_is_shaded_bodies_at_equal_aspect_with_legend_and_exaggeration():
    """Each body's outline boxes are drawn twice as 6-face meshes (deformed in colour,
    undeformed in grey); the three axes share one scale; the legend names every body; the
    title states frequency, damping, label and the exaggeration that maps the drawn motion."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    from ssstack.app.mode_plots import _body_boxes, _mode_geometry, mode_shape_plot

    st = example("40m-cubes")
    m = modes(st)
    fig = mode_shape_plot(st, m, 0)
    ax = fig.axes[0]
    meshes = [c for c in ax.collections if isinstance(c, Poly3DCollection)]
    n_boxes = sum(len(_body_boxes(b)) for b in st.bodies)
    assert len(meshes) == 2 * n_boxes
    alphas = {c.get_alpha() for c in meshes}
    assert all(0 < a < 1 for a in alphas)                      # semi-transparent
    spans = np.array([np.ptp(ax.get_xlim()), np.ptp(ax.get_ylim()), np.ptp(ax.get_zlim())])
    assert np.allclose(ax.get_box_aspect() / ax.get_box_aspect().max(), spans / spans.max(), rtol=1e-6)
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert [b.name for b in st.bodies] == labels[:len(st.bodies)] and "undeformed" in labels
    _, _, drawn = _mode_geometry(st, m, 0, 0.15)
    title = ax.get_title()
    assert f"{m.frequency_hz[0]:.4g} Hz" in title and m.labels[0] in title and "\u03b6 = " in title
    assert f"x{drawn / 1e-3:.3g}" in title
    plt.close(fig)


def _texts(ax):
    return [t.get_text() for t in ax.texts]


def test_a_tf_zero_by_symmetry_has_a_note_no_legend_entry_and_its_data_drawn():
    """40m-cubes is symmetric in y: the direct solve gives y_cm/z_g = 0 exactly. The Bode plot says
    so, lists no model line, and still draws the measured y_cm/z_g (the synthetic air data)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import ssstack
    from ssstack.app.plots import ZERO_NOTE, bode
    from ssstack.io.measured import read_measured

    st = example("40m-cubes")
    frf = ssstack.frequency_response(st, np.logspace(0, 2, 50))
    assert np.all(frf.tf("y_cm/z_g") == 0)
    fig = bode(frf, ["y_cm/z_g"])
    assert ZERO_NOTE in _texts(fig.axes[0]) and fig.axes[0].get_legend() is None
    assert not fig.axes[0].lines                               # nothing drawn, nothing listed
    plt.close(fig)
    data = read_measured("40m-cubes-air", st)
    fig = bode(frf, ["y_cm/z_g", "x_cm/x_g"], data=data)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["measured: y_cm/z_g", "40m-cubes: x_cm/x_g", "measured: x_cm/x_g"]
    assert len(fig.axes[0].lines) == len(labels)               # each listed line is drawn
    assert any(ZERO_NOTE in t and "y_cm/z_g" in t for t in _texts(fig.axes[0]))
    plt.close(fig)


def test_comparison_against_a_zero_model_lists_only_drawn_lines():
    """diagnosis-*.png of a TF the model keeps at 0: no 'model (rms ...)' entry without a line."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ssstack.app.plots import ZERO_NOTE, comparison_plot
    from ssstack.diagnosis.compare import compare
    from ssstack.io.measured import read_measured

    st = example("40m-cubes")
    data = read_measured("40m-cubes-air", st)
    cmp = compare(st, data).tf("y_cm/x_g")
    assert np.all(cmp.model == 0)
    fig = comparison_plot(cmp, title="y_cm/x_g")
    a1 = fig.axes[0]
    assert [t.get_text() for t in a1.get_legend().get_texts()] == ["measured"]
    assert ZERO_NOTE in _texts(a1) and len(a1.lines) == 1
    plt.close(fig)
    cmp2 = compare(st, data).tf("x_cm/x_g")
    fig = comparison_plot(cmp2, cmp2)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert len(labels) == 3 and labels[1].startswith("model (rms") and not _texts(fig.axes[0])
    plt.close(fig)


def test_reduced_bode_lists_only_drawn_lines():
    """A TF at zero (full and reduced) and one reduced exactly draw no empty legend entries."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ssstack.app.plots import reduced_bode

    f = np.geomspace(1, 100, 20)
    full = np.stack([1 / (1 + 1j * f), np.zeros(20), 1 / (1 + 1j * f)], axis=1)
    red = np.stack([1 / (1 + 1j * f) * 1.01, np.zeros(20), 1 / (1 + 1j * f)], axis=1)
    fig = reduced_bode(f, full, red, ["a", "b", "c"])
    ax = fig.axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert labels == ["a full", "a reduced", "a |difference|", "c full", "c reduced"]
    assert len(ax.lines) == len(labels)
    assert any("0 by symmetry (b)" in t and "exactly (c)" in t for t in _texts(ax))
    plt.close(fig)


def test_flexible_body_is_drawn_deformed_by_its_elastic_modes():
    """In a horseshoe's internal mode, the drawn horseshoe bends: its grid points' motion is the direct
    point map ``T(r) u + Phi(r) q`` (:func:`ssstack.frequency.flexible.point_map`) times one scale, and no
    rigid motion fits it; a rigid body's box keeps its 8 corners."""
    from dataclasses import replace

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ssstack.app.mode_plots import _mode_geometry, mode_shape_plot
    from ssstack.frequency.flexible import point_map
    from ssstack.model.geometry import point_kinematics

    st = example("40m-cubes-flexible")
    st = replace(st, bodies=tuple(replace(b, flexible=replace(b.flexible, mesh_size=0.0254 * 2.75, mesh_divisions=1))
                                  for b in st.bodies))
    m = modes(st)
    k = next(j for j, lab in enumerate(m.labels) if "horseshoe1 internal" in lab)
    bodies, _, drawn = _mode_geometry(st, m, k, 0.15)
    box = bodies[0][0]
    assert len(box.P) > 8 and len(box.faces) > 6
    u = box.D - box.P
    direct = np.array([point_map(st, 0, p) @ np.real(m.shapes[:, k]) for p in box.P[::7]])
    g = np.linalg.norm(u[::7]) / np.linalg.norm(direct)
    assert np.allclose(u[::7], g * direct, atol=1e-9 * drawn)
    T = np.concatenate([point_kinematics(p - np.asarray(st.bodies[0].cm)) for p in box.P])
    fit, *_ = np.linalg.lstsq(T, u.ravel(), rcond=None)
    assert np.linalg.norm(u.ravel() - T @ fit) > 0.3 * np.linalg.norm(u)      # not a rigid motion
    rigid = example("40m-cubes")
    assert all(len(b.P) == 8 for boxes in _mode_geometry(rigid, modes(rigid), 0, 0.15)[0] for b in boxes)
    fig = mode_shape_plot(st, m, k)
    plt.close(fig)
