r"""Natural modes of a stack.

By default the springs take their DC properties, as the seed does: the
stiffness at f = 0 (with loss factors) and the viscous dampers. The quadratic
eigenproblem :math:`(s^2 M + s C + K) \phi = 0` gives natural frequencies
:math:`|s|/2\pi` and damping ratios :math:`-\mathrm{Re}\,s/|s|`; the shapes are the
real, mass-normalised shapes of the undamped problem. With
``stiffness_at="resonance"`` each mode's stiffness is instead evaluated at its
own frequency (iterated to a fixed point), which gives the damping that
frequency-dependent elastomers (tables, four-pole) add.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from scipy.optimize import linear_sum_assignment

from .assembly import Assembly, assemble
from ..model.errors import UnrestrainedError
from ..model.geometry import DOF_NAMES
from ..model.stack import Stack

_ROT = {"rx", "ry", "rz"}


@dataclass(frozen=True, eq=False)
class Modes:
    """Natural modes, sorted by frequency.

    Attributes
    ----------
    frequency_hz : ndarray (m,)
    damping_ratio : ndarray (m,)
    shapes : ndarray (n, m)
        Real shapes, mass-normalised: ``shapes.T @ M @ shapes = I``.
    labels : tuple of str
        Dominant motion of each mode, e.g. ``"z bounce"``, ``"x + ry rocking"``.
    energy : ndarray (m, n_bodies, 6)
        Fraction of each mode's kinetic energy in each body's DOFs.
    dof_names, body_names : tuple of str
    stiffness_at : str
    """

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    shapes: np.ndarray
    labels: tuple
    energy: np.ndarray
    dof_names: tuple
    body_names: tuple
    stiffness_at: str = "dc"

    def __len__(self) -> int:
        return len(self.frequency_hz)

    def table(self) -> list[dict]:
        """One dict per mode: ``frequency_hz``, ``damping_ratio``, ``label``."""
        return [{"frequency_hz": float(f), "damping_ratio": float(z), "label": lab}
                for f, z, lab in zip(self.frequency_hz, self.damping_ratio, self.labels)]

    def __str__(self) -> str:
        lines = ["  #   f (Hz)    zeta     motion"]
        for k, (f, z, lab) in enumerate(zip(self.frequency_hz, self.damping_ratio, self.labels), 1):
            lines.append(f"{k:3d} {f:9.4g} {z:8.3g}     {lab}")
        return "\n".join(lines)


def _energy_fractions(shape, M, nb):
    e = shape * (M @ shape)
    e = np.abs(e) / max(np.abs(e).sum(), 1e-300)
    return e.reshape(nb, 6)


def label_mode(energy: np.ndarray, body_names) -> str:
    """Name a mode's dominant motion from its kinetic-energy fractions (n_bodies, 6)."""
    by_dof = energy.sum(axis=0)
    order = np.argsort(by_dof)[::-1]
    top = [DOF_NAMES[order[0]]]
    if by_dof[order[1]] >= 0.2 * by_dof[order[0]] and by_dof[order[1]] > 0.1:
        top.append(DOF_NAMES[order[1]])
    top.sort(key=DOF_NAMES.index)
    trans = [d for d in top if d not in _ROT]
    rots = [d for d in top if d in _ROT]
    if rots == ["rz"] and not trans:
        kind = "yaw"
    elif rots:
        kind = "rocking" if rots != ["rz"] else "sway + yaw"
    elif trans == ["z"]:
        kind = "bounce"
    else:
        kind = "sway"
    label = " + ".join(top) + " " + kind
    if len(body_names) > 1:
        share = energy.sum(axis=1)
        b = int(np.argmax(share))
        label += f" ({body_names[b]} {share[b]:.0%})"
    return label


def _condense(K, nm):
    """Static condensation of the massless DOFs (the last ones, from ``nm`` on):
    ``K_mm - K_mn K_nn^-1 K_nm`` and the map from massive to massless DOFs."""
    if nm == K.shape[0]:
        return K, np.zeros((0, nm), dtype=K.dtype)
    Knn = K[nm:, nm:]
    T = -np.linalg.solve(Knn, K[nm:, :nm])
    return K[:nm, :nm] + K[:nm, nm:] @ T, T


def _check_nodes(asm: Assembly, stack: Stack, nm: int):
    Knn = asm.dc_stiffness().real[nm:, nm:]
    if Knn.size == 0:
        return
    lam, vec = np.linalg.eigh(Knn)
    if lam.min() <= 1e-10 * max(abs(lam).max(), 1e-300):
        k = int(np.argmax(np.abs(vec[:, int(np.argmin(lam))])))
        node = stack.nodes[k // 3]
        raise UnrestrainedError(f"stack '{stack.name}': massless node '{node.name}' is unrestrained in "
                                f"'{DOF_NAMES[k % 3]}' (no spring resists that motion)")


def _check_restrained(M, Kr, stack: Stack):
    lam, vec = scipy.linalg.eigh(Kr, M)
    scale = max(abs(lam).max(), 1e-300)
    bad = np.nonzero(lam <= 1e-12 * scale)[0]
    if len(bad):
        v = vec[:, bad[0]]
        e = np.abs(v * (M @ v)).reshape(len(stack.bodies), 6)
        b, d = np.unravel_index(int(np.argmax(e)), e.shape)
        raise UnrestrainedError(
            f"stack '{stack.name}': body '{stack.bodies[b].name}' is unrestrained in "
            f"'{DOF_NAMES[d]}' (no spring resists that motion; {len(bad)} free motion(s) in all)")
    return lam, vec


def _qep(M, C, K):
    """Finite eigenvalues of (s^2 M + s C + K), with the DOF part of their vectors."""
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-K, -C]])
    B = np.block([[np.eye(n), np.zeros((n, n))], [np.zeros((n, n)), M]])
    s, V = scipy.linalg.eig(A, B)
    keep = np.isfinite(s)
    return s[keep], V[:n, keep]


def _match(phi, M, s, V):
    """Assign one eigenvalue with Im s >= 0 to each undamped shape by MAC."""
    keep = np.nonzero(s.imag >= -1e-9 * np.abs(s).max())[0]
    s, V = s[keep], V[:, keep]
    num = np.abs(phi.T @ M @ V) ** 2
    den = np.outer(np.einsum("ij,ij->j", phi, M @ phi),
                   np.real(np.einsum("ij,ij->j", V.conj(), M @ V)))
    mac = num / den
    rows, cols = linear_sum_assignment(-mac)
    out = np.empty(phi.shape[1], dtype=complex)
    out[rows] = s[cols]
    return out


def modes(stack: Stack, *, stiffness_at: str = "dc", assembly: Assembly | None = None) -> Modes:
    """Natural frequencies, damping ratios, shapes and labels of ``stack``.

    Parameters
    ----------
    stack : Stack
    stiffness_at : {"dc", "resonance"}
        ``"dc"`` uses the springs' DC properties (as the seed); ``"resonance"``
        evaluates each mode's stiffness at its own frequency.
    assembly : Assembly, optional

    Raises
    ------
    UnrestrainedError
        If some motion of a body meets no spring; names the body and DOF.
    """
    if stiffness_at not in ("dc", "resonance"):
        raise ValueError("stiffness_at must be 'dc' or 'resonance'")
    asm = assembly if assembly is not None else assemble(stack)
    nb = len(stack.bodies)
    nm = 6 * nb                       # massive DOFs first, massless node DOFs after
    M = asm.M
    K = asm.dc_stiffness()
    _check_nodes(asm, stack, nm)
    Kc, T = _condense(K.real, nm)
    lam, phi_m = _check_restrained(M[:nm, :nm], Kc, stack)
    phi = np.vstack([phi_m, T @ phi_m])
    phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, M @ phi))
    if stiffness_at == "dc":
        s = _match(phi, M, *_qep(M, asm.C, K))
        freq = np.abs(s) / (2 * np.pi)
        zeta = np.where(np.abs(s) > 0, -s.real / np.abs(s), 0.0)
    else:
        freq = np.sqrt(lam) / (2 * np.pi)
        zeta = np.zeros_like(freq)
        for m in range(len(freq)):
            f = freq[m]
            Mm = M[:nm, :nm]
            for _ in range(50):
                Kf, _ = _condense(asm.stiffness([f])[0], nm)
                mu, W = scipy.linalg.eig(Kf, Mm)
                mac = np.abs(phi[:nm, m] @ Mm @ W) ** 2 / np.real(np.einsum("ij,ij->j", W.conj(), Mm @ W))
                lam_m = mu[int(np.argmax(mac))]
                f_new = np.sqrt(max(lam_m.real, 0.0)) / (2 * np.pi)
                if abs(f_new - f) <= 1e-10 * max(f, 1e-30):
                    f = f_new
                    break
                f = f_new
            freq[m] = f
            # s^2 = -lam: the stable root s = i sqrt(lam) gives zeta
            r = 1j * np.sqrt(lam_m)
            zeta[m] = -r.real / abs(r) if abs(r) > 0 else 0.0
    zeta = np.where(np.abs(zeta) < 1e-9, 0.0, zeta)   # round-off of the eigensolver
    order = np.argsort(freq)
    freq, zeta, phi = freq[order], zeta[order], phi[:, order]
    energy = np.array([_energy_fractions(phi[:nm, k], M[:nm, :nm], nb) for k in range(phi.shape[1])])
    names = tuple(b.name for b in stack.bodies)
    labels = tuple(label_mode(e, names) for e in energy)
    return Modes(freq, zeta, phi, labels, energy, asm.dof_names, names, stiffness_at)
