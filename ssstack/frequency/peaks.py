"""Peaks over frequency of a direct-solve FRF: the worst-case gain of a block.

``sigma_max`` of the block ``inputs -> outputs`` (the SVD worst case of an isotropic
excitation; ``|H|`` for one input and one output) on a frequency grid, and its peak
refined between the grid's neighbours by direct solves at single frequencies
(:func:`reduction.norms.refine_peak`, the refinement the H-infinity norm uses). On the
direct solve, frequency-dependent springs (tables, loss factors) are exact, where a
realization is not.
"""

from __future__ import annotations

import numpy as np

from reduction.norms import Peak, refine_peak

from .assembly import Assembly, assemble
from .frf import FRF
from .solve import frequency_response
from ..model.stack import Stack


def block(frf: FRF, inputs, outputs) -> np.ndarray:
    """The (nf, len(outputs), len(inputs)) block of ``frf`` from ``inputs`` to ``outputs``."""
    ii = [frf.inputs.index(x) for x in inputs]
    oo = [frf.outputs.index(x) for x in outputs]
    return frf.values[:, oo][:, :, ii]


def sigma_max(frf: FRF, inputs, outputs) -> np.ndarray:
    """``sigma_max`` over frequency of the block from ``inputs`` to ``outputs``."""
    return np.linalg.svd(block(frf, inputs, outputs), compute_uv=False)[:, 0]


class _DirectGain:
    """``sigma_max`` of the block at given frequencies (Hz) by the direct solve."""

    def __init__(self, stack: Stack, asm: Assembly, inputs, outputs):
        self.stack, self.asm, self.inputs, self.outputs = stack, asm, inputs, outputs

    def __call__(self, f_hz) -> np.ndarray:
        frf = frequency_response(self.stack, f_hz, assembly=self.asm)
        return sigma_max(frf, self.inputs, self.outputs)


def peak_gain(stack: Stack, f_hz, inputs, outputs, *, frf: FRF | None = None, assembly: Assembly | None = None,
              rtol: float = 1e-6) -> Peak:
    """The largest ``sigma_max`` of the block ``inputs -> outputs`` over frequency.

    Parameters
    ----------
    stack : Stack
    f_hz : array_like
        Increasing frequencies (Hz) > 0 to search on.
    inputs, outputs : sequence of str
        Excitation and sensor names.
    frf : FRF, optional
        The direct solve on ``f_hz``, if already at hand.
    assembly : Assembly, optional
        Reuse matrices already assembled.
    rtol : float
        Tolerance of the peak's refinement in log frequency.

    Returns
    -------
    Peak
        ``x`` the peak frequency (Hz), ``value`` the gain there.
    """
    f = np.asarray(f_hz, dtype=float)
    asm = assembly if assembly is not None else assemble(stack)
    if frf is None:
        frf = frequency_response(stack, f, assembly=asm)
    s = sigma_max(frf, inputs, outputs)
    k = int(np.argmax(s))
    if len(f) < 2:
        return Peak(float(f[k]), float(s[k]))
    return refine_peak(_DirectGain(stack, asm, inputs, outputs), f, s, k, rtol)
