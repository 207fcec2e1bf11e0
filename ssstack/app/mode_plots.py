"""Mode shapes in 3D: shaded, semi-transparent bodies (a mesh of each body's outline) over the
undeformed stack in grey, at equal aspect, with a legend of bodies and the exaggeration stated;
the GIF and the inline animation are frames of the same picture."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .mpl import pyplot as _plt


def _body_boxes(body):
    """(centre, size) boxes to draw a body: its outline, or a box with its inertia."""
    if body.outline is not None:
        return [(np.asarray(b.center, float), np.asarray(b.size, float)) for b in body.outline.boxes()]
    J = np.diag(np.asarray(body.inertia))
    s2 = np.maximum(6.0 / body.mass * (J.sum() / 2 - J), 1e-8)    # I_x = m (b^2 + c^2) / 12 ...
    return [(np.asarray(body.cm, float), np.sqrt(s2))]


_EDGES = [(0, 1), (1, 3), (3, 2), (2, 0), (4, 5), (5, 7), (7, 6), (6, 4), (0, 4), (1, 5), (2, 6), (3, 7)]


def _corners(c, s):
    return np.array([c + 0.5 * s * np.array([i, j, k]) for i in (-1, 1) for j in (-1, 1) for k in (-1, 1)])


# the six faces of a box, as indices into :func:`_corners` (index = 4 i + 2 j + k)
_FACES = [(0, 1, 3, 2), (4, 5, 7, 6), (0, 1, 5, 4), (2, 3, 7, 6), (0, 2, 6, 4), (1, 3, 7, 5)]


class DrawnBox(NamedTuple):
    """One box of a body's picture: its points undeformed ``P`` and deformed ``D`` (n, 3) and its faces
    (index quadruples into them): the 8 corners and 6 faces of a rigid body's box, a grid on each face of
    a flexible body's (so that its elastic deformation shows)."""

    P: np.ndarray
    D: np.ndarray
    faces: tuple


#: Grid divisions per box edge in the picture of a flexible body.
FLEX_DIVISIONS = 6


def _box_surface(c, s, d: int):
    """Points and quadrilateral faces of a grid of ``d x d`` cells on each of the six faces of a box."""
    t = np.linspace(-0.5, 0.5, d + 1)
    pts, faces = [], []
    for a in range(3):
        b, e = [x for x in range(3) if x != a]
        for side in (-0.5, 0.5):
            base = len(pts)
            for u in t:
                for v in t:
                    p = np.zeros(3)
                    p[a], p[b], p[e] = side, u, v
                    pts.append(np.asarray(c) + p * np.asarray(s))
            faces += [(base + i * (d + 1) + j, base + (i + 1) * (d + 1) + j, base + (i + 1) * (d + 1) + j + 1,
                       base + i * (d + 1) + j + 1) for i in range(d) for j in range(d)]
    return np.array(pts), tuple(faces)


def _point_motion(stack, i: int, points: np.ndarray, q: np.ndarray) -> np.ndarray:
    """The motion (n, 3) of ``points`` of body ``i`` in the stack's DOF vector ``q``: rigid ``T(r) u``, plus the
    elastic ``Phi(r) q_e`` of a flexible body."""
    from ..model.geometry import point_kinematics

    b = stack.bodies[i]
    r = np.atleast_2d(points) - np.asarray(b.cm)
    u = np.einsum("pij,j->pi", np.array([point_kinematics(x) for x in r]), q[6 * i:6 * i + 6])
    if b.flexible is not None and b.n_modes:
        o = stack.elastic_offset[b.name]
        u = u + b.free_modes().at(points) @ q[o:o + b.n_modes]
    return u


def _mode_geometry(stack, modes, k, amplitude):
    """The drawn boxes of every body (:class:`DrawnBox`), spring end points for mode ``k``, and the largest
    displacement drawn (m).

    The shape is scaled so that the largest displacement of any drawn point is ``amplitude``
    times the largest body size (normalising by the CM translations alone would blow up
    rotation-dominated modes, e.g. yaw, far beyond the small-motion picture)."""
    q = np.real(modes.shapes[:, k])
    scale_len = max(max(float(np.max(s)) for _, s in _body_boxes(b)) for b in stack.bodies)
    boxes = []
    for i, b in enumerate(stack.bodies):
        flexible = b.flexible is not None and b.n_modes
        mine = []
        for c, s in _body_boxes(b):
            P, faces = _box_surface(c, s, FLEX_DIVISIONS) if flexible else (_corners(c, s), tuple(_FACES))
            mine.append((P, _point_motion(stack, i, P, q), faces))
        boxes.append(mine)
    largest = max(float(np.max(np.linalg.norm(u, axis=1))) for mine in boxes for _, u, _ in mine)
    drawn = amplitude * scale_len
    g = drawn / max(largest, 1e-300)
    out = [[DrawnBox(P, P + g * u, faces) for P, u, faces in mine] for mine in boxes]
    springs = []
    index = {b.name: i for i, b in enumerate(stack.bodies)}
    for sp in stack.springs:
        ends = []
        for name, p in ((sp.body_a, sp.point_a), (sp.body_b, sp.point_b)):
            p = np.asarray(p, float)
            ends.append((p, p + g * _point_motion(stack, index[name], p, q)[0]) if name in index else (p, p))
        springs.append(ends)
    return out, springs, drawn


def drawn_motion(stack, modes, k, amplitude=0.15) -> float:
    """The largest point motion (m) drawn in mode ``k``'s picture: ``amplitude`` times the
    largest body size; a 1 mm motion is drawn ``drawn_motion / 1 mm`` times larger."""
    return _mode_geometry(stack, modes, k, amplitude)[2]


def exaggeration_text(drawn_m: float) -> str:
    """How much the drawn motion is exaggerated: a 1 mm peak motion drawn as ``drawn_m``."""
    return f"motion x{drawn_m / 1e-3:.3g}: 1 mm peak drawn as {drawn_m * 1e3:.3g} mm"


def mode_title(stack, modes, k, drawn_m: float) -> str:
    """The title of mode ``k``'s picture: number, frequency, damping, label and exaggeration."""
    return (f"{stack.name}: mode {k + 1}, {modes.frequency_hz[k]:.4g} Hz, \u03b6 = {modes.damping_ratio[k]:.3g}, "
            f"{modes.labels[k]}\n{exaggeration_text(drawn_m)}")


def _equal_limits(ax, points, pad):
    """Axis limits with one scale on x, y and z (each range at least a third of the largest)."""
    lo, hi = points.min(axis=0) - pad, points.max(axis=0) + pad
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    half = np.maximum(half, half.max() / 3)
    for setter, c, h in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre, half):
        setter(c - h, c + h)
    ax.set_box_aspect(tuple(half / half.max()))


def mode_shape_plot(stack, modes, k, *, amplitude=0.15, ax=None, phase=1.0, geometry=None):
    """A mode shape in 3D: each body a shaded, semi-transparent mesh of its outline (boxes,
    plates, horseshoes), deformed (a flexible body's with its elastic modes, on a grid of its faces),
    over the undeformed stack in grey; springs as black lines
    between their attachment points; one scale on all three axes; a legend naming the bodies;
    frequency, damping, label and the exaggeration factor in the title.

    ``k`` is 0-based; ``amplitude`` is the largest point motion drawn, as a fraction of the
    largest body size; ``phase`` scales the deformation (for animation); ``geometry``, the
    ``_mode_geometry`` of the same mode and amplitude, computed once for all the frames of an animation.
    """
    plt = _plt()
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    if ax is None:
        fig = plt.figure(figsize=(6.4, 5.8))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    bodies, springs, drawn = _mode_geometry(stack, modes, k, amplitude) if geometry is None else geometry
    handles = []
    for j, (body, boxes) in enumerate(zip(stack.bodies, bodies)):
        color = f"C{j % 10}"
        for P, D, faces in boxes:
            Dp = P + phase * (D - P)
            grid = len(faces) > len(_FACES)
            ax.add_collection3d(Poly3DCollection([P[list(f)] for f in faces], facecolor="0.55", alpha=0.12,
                                                 edgecolor="none" if grid else "0.45", linewidths=0.7,
                                                 linestyles="--"))
            ax.add_collection3d(Poly3DCollection([Dp[list(f)] for f in faces], facecolor=color, alpha=0.35,
                                                 edgecolor=color, linewidths=0.3 if grid else 0.8))
        handles.append(Patch(facecolor=color, edgecolor=color, alpha=0.6, label=body.name))
    for (pa, da), (pb, db) in springs:
        ax.plot(*zip(pa + phase * (da - pa), pb + phase * (db - pb)), color="k", lw=0.8)
    handles.append(Patch(facecolor="0.55", edgecolor="0.45", alpha=0.4, linestyle="--", label="undeformed"))
    if springs:
        handles.append(Line2D([], [], color="k", lw=0.8, label="springs"))
    allp = np.concatenate([box.P for boxes in bodies for box in boxes]
                          + [np.array([e[0] for e in ends]) for ends in springs])
    _equal_limits(ax, allp, drawn)
    from matplotlib.ticker import MaxNLocator
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(4))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.legend(handles=handles, loc="upper left", fontsize="x-small", framealpha=0.8)
    ax.set_title(mode_title(stack, modes, k, drawn), fontsize="medium")
    if ax is fig.axes[0] and len(fig.axes) == 1:
        fig.subplots_adjust(left=0.02, right=0.95, bottom=0.04, top=0.9)
    return fig


def _mode_anim(stack, modes, k, *, amplitude=0.15, frames=24, figsize=(6.4, 5.8), dpi=None, compact=False):
    """The figure and the ``FuncAnimation`` of mode ``k`` (0-based) over one period: each
    frame redraws :func:`mode_shape_plot` with the deformation scaled by ``sin``.
    ``compact`` shrinks the tick labels and the title for a small figure."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation

    fig = plt.figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot(projection="3d")
    geometry = _mode_geometry(stack, modes, k, amplitude)          # the same in every frame

    def draw(i):
        ax.cla()
        mode_shape_plot(stack, modes, k, amplitude=amplitude, ax=ax, phase=float(np.sin(2 * np.pi * i / frames)),
                        geometry=geometry)
        if compact:
            ax.tick_params(labelsize=7)
            ax.title.set_fontsize(8)
        return []
    return fig, FuncAnimation(fig, draw, frames=frames, blit=False)


def mode_animation(stack, modes, k, path, *, amplitude=0.15, frames=24, fps=12):
    """Write an animated GIF of mode ``k`` (0-based) to ``path`` (Pillow, whole or not at all);
    returns the path."""
    plt = _plt()
    from matplotlib.animation import PillowWriter

    from ..io.atomic import atomic_path

    fig, anim = _mode_anim(stack, modes, k, amplitude=amplitude, frames=frames)
    try:
        with atomic_path(path) as tmp:
            anim.save(str(tmp), writer=PillowWriter(fps=fps))
    finally:
        plt.close(fig)
    return path


def mode_animation_html(stack_or_modes, mode_index, *, modes=None, amplitude=0.15, frames=20, fps=10,
                        figsize=(5.6, 5.1), dpi=72) -> str:
    """A mode animation as a self-contained HTML/JavaScript string, for notebooks.

    The frames are those of :func:`mode_animation` (each one a :func:`mode_shape_plot`),
    embedded as PNGs by ``matplotlib.animation.FuncAnimation.to_jshtml`` with play,
    step and loop controls. Show it inline with
    ``IPython.display.display(IPython.display.HTML(html))``.

    Parameters
    ----------
    stack_or_modes : Stack or (Stack, Modes)
        The stack, whose modes are then computed with its springs at DC
        (:func:`ssstack.frequency.modes`), or a ``(stack, modes)`` pair to show modes already
        computed (e.g. with ``stiffness_at="resonance"``). A :class:`~ssstack.frequency.modes.Modes`
        alone cannot be drawn: the bodies' shapes and the spring points are the stack's.
    mode_index : int
        0-based index of the mode (``mode_index=3`` is the 4th mode in
        ``ssstack modes``'s numbering).
    modes : Modes, optional
        The modes, when ``stack_or_modes`` is a stack (an alternative to the pair).
    amplitude : float
        Largest translation of a body as a fraction of the largest body size.
    frames : int
        Frames per period of the motion.
    fps : float
        Frames per second when played.
    figsize : (float, float)
        Figure size in inches.
    dpi : float
        Resolution of the embedded frames; the string grows with ``frames * dpi**2``
        (about 1 MB for the defaults).

    Returns
    -------
    str
        HTML with the frames embedded (base64 PNG) and the JavaScript player.

    Raises
    ------
    TypeError
        If ``stack_or_modes`` is neither a stack nor a ``(stack, modes)`` pair.
    IndexError
        If there is no mode ``mode_index``.

    Examples
    --------
    >>> import ssstack
    >>> from ssstack.app.plots import mode_animation_html
    >>> html = mode_animation_html(ssstack.load("single-stage-viton"), 3)   # the 9.06 Hz z bounce
    >>> from IPython.display import HTML, display
    >>> display(HTML(html))                                     # doctest: +SKIP
    """
    from ..model.stack import Stack
    from ..frequency.modes import Modes, modes as compute_modes

    if isinstance(stack_or_modes, Stack):
        stack = stack_or_modes
    elif (isinstance(stack_or_modes, tuple) and len(stack_or_modes) == 2
          and isinstance(stack_or_modes[0], Stack) and isinstance(stack_or_modes[1], Modes)):
        stack, modes = stack_or_modes
    else:
        raise TypeError("mode_animation_html needs a Stack or a (Stack, Modes) pair, got "
                        f"{type(stack_or_modes).__name__}: a Modes alone cannot be drawn without its stack")
    if modes is None:
        modes = compute_modes(stack)
    n = len(modes)
    if not (isinstance(mode_index, (int, np.integer)) and 0 <= mode_index < n):
        raise IndexError(f"no mode index {mode_index!r}: {stack.name} has modes 0..{n - 1} (0-based)")
    plt = _plt()
    fig, anim = _mode_anim(stack, modes, int(mode_index), amplitude=amplitude, frames=frames,
                           figsize=figsize, dpi=dpi, compact=True)
    try:
        return anim.to_jshtml(fps=fps, default_mode="loop")
    finally:
        plt.close(fig)
