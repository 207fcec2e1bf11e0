"""Plots. This module only consumes results; matplotlib is imported here alone."""

from __future__ import annotations

import numpy as np


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline"):
        try:
            matplotlib.use("Agg")
        except Exception:  # an interactive session keeps its backend
            pass
    import matplotlib.pyplot as plt

    return plt


def bode(frf, tfs=None, axes=None, label_prefix: str = ""):
    """Bode diagram of one or several TFs of an :class:`~ssstack.frequency.frf.FRF`.

    Magnitude on log-log axes, phase in degrees on a log frequency axis; the
    legend names the stack and the TF.

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _plt()
    names = tuple(tfs) if tfs else frf.names
    if axes is None:
        fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5),
                                 gridspec_kw={"height_ratios": [2, 1]})
    else:
        fig = axes[0].figure
    f = frf.freq_hz
    for name in names:
        h = frf.tf(name)
        label = f"{label_prefix or frf.title}: {name}" if (label_prefix or frf.title) else name
        mag = np.abs(h)
        line, = axes[0].loglog(f, np.where(mag > 0, mag, np.nan), label=label)
        axes[1].semilogx(f, np.degrees(np.angle(h)), color=line.get_color())
    units = {frf.units(n) for n in names}
    unit = units.pop() if len(units) == 1 else ""
    axes[0].set_ylabel(f"magnitude ({unit})" if unit else "magnitude")
    axes[1].set_ylabel("phase (deg)")
    axes[1].set_xlabel("frequency (Hz)")
    axes[1].set_yticks([-180, -90, 0, 90, 180])
    for ax in axes:
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize="small")
    fig.tight_layout()
    return fig


def sigma_plot(f_hz, smax, smin=None, *, label: str = "", unit: str = "", ax=None):
    """Singular values over frequency (the SVD worst and best case)."""
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
    else:
        fig = ax.figure
    line, = ax.loglog(f_hz, smax, label=f"{label} sigma_max".strip())
    if smin is not None:
        ax.loglog(f_hz, smin, "--", color=line.get_color(), label=f"{label} sigma_min".strip())
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"singular value ({unit})" if unit else "singular value")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def trend_plot(table, parameter: str, metric: str):
    """A sweep's metric against a parameter, one dot per variant (a table from
    :func:`ssstack.studies.sweep.sweep`)."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(table[parameter], table[metric], ".", ms=3)
    ax.set_xlabel(parameter)
    ax.set_ylabel(metric)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return fig


def hsv_plot(result, ax=None):
    """Hankel singular values of a :class:`reduction.balanced.ReductionResult`, the kept
    ones marked, with the a-priori bound and the achieved error."""
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4))
    else:
        fig = ax.figure
    k = np.arange(1, len(result.hsv) + 1)
    hsv = np.maximum(result.hsv, 1e-300)
    ax.semilogy(k, hsv, ".", color="0.6", label="Hankel singular values")
    ax.semilogy(k[:result.order], hsv[:result.order], "o", label=f"kept ({result.order})")
    ax.axhline(result.bound, color="C3", ls="--", label=f"bound 2 sum(discarded) = {result.bound:.3g}")
    ax.axhline(result.achieved_error, color="C2", ls=":", label=f"achieved error = {result.achieved_error:.3g}")
    ax.set_xlabel("index")
    ax.set_ylabel("Hankel singular value")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def noise_plot(budget, sensors=None, ax=None):
    """ASD of sensors under ground motion, with the ground spectrum and the worst case."""
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4.5))
    else:
        fig = ax.figure
    f = budget.freq_hz
    ax.loglog(f, budget.ground, color="0.5", label="ground (each DOF)")
    for name in sensors or budget.sensors:
        ax.loglog(f, budget.asd[:, budget.sensors.index(name)], label=name)
    ax.loglog(f, budget.worst_case, "k--", lw=1, label="isotropic worst case")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("ASD (m/sqrt(Hz) or rad/sqrt(Hz))")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="small")
    fig.tight_layout()
    return fig


def reduced_bode(f_hz, full, reduced, names, *, title: str = "", unit: str = "", ax=None):
    """Magnitudes of the full and the reduced model and of their difference.

    Parameters
    ----------
    f_hz : (nf,) array
    full, reduced : (nf, k) complex arrays
        The responses of the k TFs ``names`` (e.g. the direct solve and the reduced model).
    """
    plt = _plt()
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4.5))
    else:
        fig = ax.figure
    full, reduced = np.atleast_2d(np.asarray(full).T).T, np.atleast_2d(np.asarray(reduced).T).T
    for k, name in enumerate(names):
        line, = ax.loglog(f_hz, np.abs(full[:, k]), lw=2, alpha=0.6, label=f"{name} full")
        ax.loglog(f_hz, np.abs(reduced[:, k]), "--", color=line.get_color(), label=f"{name} reduced")
        ax.loglog(f_hz, np.abs(full[:, k] - reduced[:, k]), ":", color=line.get_color(), label=f"{name} |difference|")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel(f"magnitude ({unit})" if unit else "magnitude")
    if title:
        ax.set_title(title, fontsize="medium")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize="x-small", ncol=2)
    fig.tight_layout()
    return fig


def comparison_plot(before, after=None, *, title: str = "", unit: str = ""):
    """Model, data and residual of one TF (:class:`ssstack.diagnosis.compare.TFComparison`), and the
    extended model's when ``after`` is given.

    Top: magnitudes (data as dots, the model as a line, the extended model dashed). Bottom:
    the residual ``20 log10 |data / model|`` in dB.
    """
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, sharex=True, figsize=(7, 5.5), gridspec_kw={"height_ratios": [2, 1]})
    f = before.freq_hz
    a1.loglog(f, np.abs(before.data), ".", ms=2, color="0.3", label="measured")
    a1.loglog(f, np.abs(before.model), color="C0", label=f"model (rms {before.rms_db:.2f} dB)")
    a2.semilogx(f, before.residual_db, color="C0", lw=0.8, label="model")
    if after is not None:
        a1.loglog(f, np.abs(after.model), "--", color="C3", label=f"extended model (rms {after.rms_db:.2f} dB)")
        a2.semilogx(f, after.residual_db, color="C3", lw=0.8, label="extended model")
    a2.axhline(0, color="k", lw=0.5)
    a1.set_ylabel(f"|{before.name}| ({unit})" if unit else f"|{before.name}|")
    a2.set_ylabel("residual (dB)")
    a2.set_xlabel("frequency (Hz)")
    for ax in (a1, a2):
        ax.grid(True, which="both", alpha=0.3)
    a1.legend(fontsize="small")
    if title:
        a1.set_title(title, fontsize="medium")
    fig.tight_layout()
    return fig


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


def _mode_geometry(stack, modes, k, amplitude):
    """Undeformed and deformed corner sets of every body and spring end points for mode ``k``.

    The shape is scaled so that the largest displacement of any drawn corner is ``amplitude``
    times the largest body size (normalising by the CM translations alone would blow up
    rotation-dominated modes, e.g. yaw, far beyond the small-motion picture)."""
    from ..model.geometry import point_kinematics
    q = np.real(modes.shapes[:, k])
    scale_len = max(max(float(np.max(s)) for _, s in _body_boxes(b)) for b in stack.bodies)
    largest = 0.0
    for i, b in enumerate(stack.bodies):
        for c, s in _body_boxes(b):
            r = _corners(c, s) - np.asarray(b.cm)
            u = np.einsum("pij,j->pi", np.array([point_kinematics(x) for x in r]), q[6 * i:6 * i + 6])
            largest = max(largest, float(np.max(np.linalg.norm(u, axis=1))))
    qn = q / max(largest, 1e-300) * amplitude * scale_len
    out = []
    for i, b in enumerate(stack.bodies):
        qi = qn[6 * i:6 * i + 6]
        boxes = []
        for c, s in _body_boxes(b):
            P = _corners(c, s)
            D = np.array([p + point_kinematics(p - np.asarray(b.cm)) @ qi for p in P])
            boxes.append((P, D))
        out.append(boxes)
    springs = []
    index = {b.name: i for i, b in enumerate(stack.bodies)}
    for sp in stack.springs:
        ends = []
        for name, p in ((sp.body_a, sp.point_a), (sp.body_b, sp.point_b)):
            p = np.asarray(p, float)
            if name in index:
                b = stack.bodies[index[name]]
                i = index[name]
                ends.append((p, p + point_kinematics(p - np.asarray(b.cm)) @ qn[6 * i:6 * i + 6]))
            else:
                ends.append((p, p))
        springs.append(ends)
    return out, springs


def mode_shape_plot(stack, modes, k, *, amplitude=0.15, ax=None, phase=1.0):
    """A mode shape in 3D: bodies as their shapes (boxes, plates, horseshoes), springs as lines
    between their attachment points, deformed (solid) over undeformed (grey); frequency and
    label in the title. ``k`` is 0-based; ``phase`` scales the deformation (for animation)."""
    plt = _plt()
    if ax is None:
        fig = plt.figure(figsize=(6, 5.5))
        ax = fig.add_subplot(projection="3d")
    else:
        fig = ax.figure
    bodies, springs = _mode_geometry(stack, modes, k, amplitude)
    for j, boxes in enumerate(bodies):
        color = f"C{j % 10}"
        for P, D in boxes:
            Dp = P + phase * (D - P)
            for a, b in _EDGES:
                ax.plot(*zip(P[a], P[b]), color="0.75", lw=0.6)
                ax.plot(*zip(Dp[a], Dp[b]), color=color, lw=1.2)
    for (pa, da), (pb, db) in springs:
        ax.plot(*zip(pa + phase * (da - pa), pb + phase * (db - pb)), color="k", lw=0.8)
    allp = np.concatenate([P for boxes in bodies for P, _ in boxes])
    c, r = allp.mean(axis=0), 0.6 * np.ptp(allp, axis=0).max()
    ax.set_xlim(c[0] - r, c[0] + r)
    ax.set_ylim(c[1] - r, c[1] + r)
    ax.set_zlim(c[2] - r, c[2] + r)
    from matplotlib.ticker import MaxNLocator
    for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
        axis.set_major_locator(MaxNLocator(5))
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m)")
    ax.set_title(f"{stack.name}: mode {k + 1}, {modes.frequency_hz[k]:.4g} Hz, {modes.labels[k]}", fontsize="medium")
    return fig


def _mode_anim(stack, modes, k, *, amplitude=0.15, frames=24, figsize=(5, 4.6), dpi=None, compact=False):
    """The figure and the ``FuncAnimation`` of mode ``k`` (0-based) over one period: each
    frame redraws :func:`mode_shape_plot` with the deformation scaled by ``sin``.
    ``compact`` thins and shrinks the tick labels for a small figure."""
    plt = _plt()
    from matplotlib.animation import FuncAnimation
    from matplotlib.ticker import MaxNLocator

    fig = plt.figure(figsize=figsize, dpi=dpi)
    ax = fig.add_subplot(projection="3d")

    def draw(i):
        ax.cla()
        mode_shape_plot(stack, modes, k, amplitude=amplitude, ax=ax, phase=float(np.sin(2 * np.pi * i / frames)))
        if compact:
            for axis in (ax.xaxis, ax.yaxis, ax.zaxis):
                axis.set_major_locator(MaxNLocator(4))
            ax.tick_params(labelsize=7)
            ax.title.set_fontsize(9)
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
                        figsize=(4.5, 4.0), dpi=72) -> str:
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
