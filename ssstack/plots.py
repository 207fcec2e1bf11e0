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
    """Bode diagram of one or several TFs of an :class:`~ssstack.frf.FRF`.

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
