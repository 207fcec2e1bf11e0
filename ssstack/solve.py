r"""The direct frequency solve: the ground truth of ssstack.

At each frequency :math:`Z(\omega) X = R(\omega)` is solved for every
excitation at once, with :math:`Z = -\omega^2 M + i\omega C + K(\omega)`.

Methods (``method="auto"`` picks one):

* ``"dense"`` — one batched LAPACK solve over all frequencies; for small stacks.
* ``"banded"`` — the DOFs are ordered by reverse Cuthill–McKee, which makes Z
  banded with bandwidth ``b`` (small for stacks: bodies touch only their
  neighbours); LAPACK's pivoted band solver ``zgbsv`` then costs ``O(n b^2)``
  per frequency. Z is built in band storage directly, never dense.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg.lapack import zgbsv
from scipy.sparse import csr_matrix
from scipy.sparse.csgraph import reverse_cuthill_mckee

from .assembly import Assembly, assemble
from .frf import FRF
from .model import GroundMotion, Stack

_CHUNK_BYTES = 64 * 2**20


def _bandwidth_ordering(asm: Assembly):
    pattern = np.abs(asm.M) + np.abs(asm.C) + np.abs(asm.K0)
    for K in asm.Km:
        pattern = pattern + np.abs(K)
    perm = reverse_cuthill_mckee(csr_matrix(pattern != 0), symmetric_mode=True)
    P = pattern[np.ix_(perm, perm)] != 0
    i, j = np.nonzero(P)
    bw = int(np.max(np.abs(i - j))) if len(i) else 0
    return perm, bw


def _to_band(A: np.ndarray, bw: int) -> np.ndarray:
    """LAPACK general band storage ``ab[bw + i - j, j] = A[i, j]``."""
    n = A.shape[0]
    ab = np.zeros((2 * bw + 1, n), dtype=A.dtype)
    for d in range(-bw, bw + 1):
        diag = np.diagonal(A, offset=d)  # A[i, i + d]
        if d >= 0:
            ab[bw - d, d:] = diag
        else:
            ab[bw - d, :n + d] = diag
    return ab


def choose_method(asm: Assembly) -> str:
    """``"dense"`` for small stacks, ``"banded"`` for larger ones with small bandwidth."""
    if asm.n <= 12:
        return "dense"
    _, bw = _bandwidth_ordering(asm)
    return "banded" if 3 * bw <= asm.n else "dense"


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
    if method == "auto":
        method = choose_method(asm)
    n, ne = asm.n, len(asm.exc_names)
    X = np.empty((len(f), n, ne), dtype=complex)
    if ne == 0:
        return X
    if method == "dense":
        chunk = max(1, _CHUNK_BYTES // (16 * n * n))
        for a in range(0, len(f), chunk):
            fc = f[a:a + chunk]
            X[a:a + chunk] = np.linalg.solve(asm.dynamic_stiffness(fc), asm.excitation_force(fc))
        return X
    if method != "banded":
        raise ValueError(f"unknown method '{method}' (auto, dense or banded)")
    perm, bw = _bandwidth_ordering(asm)
    ix = np.ix_(perm, perm)

    def band(A):  # zgbsv wants bw extra rows on top for the fill-in of pivoting
        return np.vstack([np.zeros((bw, n), dtype=complex), _to_band(A[ix].astype(complex), bw)])

    Mb, Cb, K0b = band(asm.M), band(asm.C), band(asm.K0)
    Kmb = [band(K) for K in asm.Km]
    km = [m.at(f) for m in asm.models]
    w = 2 * np.pi * f
    chunk = max(1, _CHUNK_BYTES // (16 * n * max(ne, 1)))
    for a in range(0, len(f), chunk):
        R = asm.excitation_force(f[a:a + chunk])[:, perm, :]
        for t in range(R.shape[0]):
            k = a + t
            Zb = K0b + (1j * w[k]) * Cb - (w[k] * w[k]) * Mb
            for c, Kb in zip(km, Kmb):
                Zb += c[k] * Kb
            _, _, x, info = zgbsv(bw, bw, Zb, R[t], overwrite_ab=1, overwrite_b=0)
            if info > 0:
                raise np.linalg.LinAlgError(f"Z is singular at {f[k]:g} Hz")
            X[k][perm] = x
    return X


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
