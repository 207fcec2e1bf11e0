r"""The direct frequency solve: the ground truth of ssstack.

At each frequency :math:`Z(\omega) X = R(\omega)` is solved for every
excitation at once, with

.. math:: Z(\omega) = -\omega^2 M + i\omega C + K_0 + \sum_m k_m(\omega) K_m .

Small stacks are solved by one batched dense LAPACK call over all frequencies;
larger ones in band form after a reverse Cuthill–McKee ordering (bodies touch
only their neighbours, so the bandwidth is small), by ``zgbsv`` at ``O(n b^2)``
per frequency (:func:`reduction.solve_sum`).
"""

from __future__ import annotations

import numpy as np

from reduction.linsolve import choose, solve_sum

from .assembly import Assembly, assemble
from .frf import FRF
from ..model.stack import GroundMotion, Stack


def _terms(asm: Assembly, f: np.ndarray):
    w = 2 * np.pi * f
    mats = [asm.M, asm.C, asm.K0, *asm.Km]
    coeffs = [-(w * w), 1j * w, np.ones_like(w), *[m.at(f) for m in asm.models]]
    return mats, np.array(coeffs, dtype=complex)


def choose_method(asm: Assembly) -> str:
    """``"dense"`` for small stacks, ``"banded"`` for larger ones with small bandwidth."""
    return choose([asm.M, asm.C, asm.K0, *asm.Km])


def solve_dofs(asm: Assembly, f_hz, method: str = "auto") -> np.ndarray:
    """DOF responses to every excitation, shape (nf, n, n_exc).

    Parameters
    ----------
    asm : Assembly
    f_hz : array_like
        Frequencies (Hz).
    method : {"auto", "dense", "banded"}
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    mats, coeffs = _terms(asm, f)
    try:
        return solve_sum(mats, coeffs, lambda a, b: asm.excitation_force(f[a:b]), method,
                         labels=f)
    except np.linalg.LinAlgError as exc:
        raise np.linalg.LinAlgError(f"{exc} Hz (a mode with no damping exactly at that frequency?)") from None


def _units(stack: Stack):
    powers = {"displacement": "", "velocity": "/s", "acceleration": "/s^2"}
    out = tuple(("rad" if s.kind == "rotation" else "m") + powers[s.quantity] for s in stack.sensors)
    inp = []
    for e in stack.excitations:
        if isinstance(e, GroundMotion):
            inp.append("rad" if e.dof.startswith("r") else "m")
        else:
            inp.append("N" if e.kind == "force" else "N m")
    return out, tuple(inp)


def frequency_response(stack: Stack, f_hz, *, method: str = "auto", assembly: Assembly | None = None) -> FRF:
    """Direct frequency solve of ``stack`` from every excitation to every sensor.

    Parameters
    ----------
    stack : Stack
    f_hz : array_like
        Frequencies (Hz), >= 0.
    method : {"auto", "dense", "banded"}
    assembly : Assembly, optional
        Reuse matrices already assembled.

    Returns
    -------
    FRF
        ``values[k, i, j]`` is sensor ``i`` per unit excitation ``j`` at ``f_hz[k]``;
        declared TFs are available by name (:meth:`FRF.tf`).
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError("frequencies must be finite and >= 0 Hz")
    asm = assembly if assembly is not None else assemble(stack)
    X = solve_dofs(asm, f, method)
    Y = np.einsum("sn,fne->fse", asm.S, X)
    iw = 2j * np.pi * f
    Y *= iw[:, None, None] ** asm.sensor_power[None, :, None]
    out_units, in_units = _units(stack)
    aliases = tuple((t.name, t.sensor, t.excitation) for t in stack.tfs)
    return FRF(f, asm.sensor_names, asm.exc_names, Y, stack.name, aliases, out_units, in_units)


def residual(asm: Assembly, f_hz, X) -> np.ndarray:
    """Relative residual ``||Z X - R|| / (||Z|| ||X|| + ||R||)`` at each frequency."""
    Z = asm.dynamic_stiffness(f_hz)
    R = asm.excitation_force(f_hz)
    r = np.linalg.norm(Z @ X - R, axis=(1, 2))
    scale = np.linalg.norm(Z, axis=(1, 2)) * np.linalg.norm(X, axis=(1, 2)) + np.linalg.norm(R, axis=(1, 2))
    return r / scale
