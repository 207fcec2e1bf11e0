"""Natural modes of a batch of variants (:class:`ssstack.frequency.parametric.VariantMatrices`),
computed as :func:`ssstack.frequency.modes.modes` computes them, in batched LAPACK calls.

The undamped shapes come from the batched real DC stiffness (Cholesky of the mass, batched
``eigh``); the frequencies from the damped problem ``(s^2 M + s C + K) phi = 0``: when no
variant has damping or a complex DC stiffness, ``s = i sqrt(lambda)`` exactly; otherwise a
batched ``eig`` of the first-order form, each undamped shape matched to a root by MAC. The
mode labels are those of :func:`ssstack.frequency.modes.label_mode`, made once per distinct
dominant motion.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..model.errors import NonFiniteError
from .modes import label_mode


@dataclass(frozen=True, eq=False)
class VariantModes:
    """Modes of each variant, sorted by frequency: ``frequency_hz`` (nv, m), ``damping_ratio``
    (nv, m), ``energy`` (nv, m, n_bodies, 6) and the label of every mode (nv, m) as an index
    into ``label_names``."""

    frequency_hz: np.ndarray
    damping_ratio: np.ndarray
    energy: np.ndarray
    label_index: np.ndarray
    label_names: tuple

    def matching(self, test) -> np.ndarray:
        """(nv, m) booleans: the modes whose label passes ``test(label)``."""
        ok = np.array([bool(test(s)) for s in self.label_names], dtype=bool)
        return ok[self.label_index]


def _shapes(M, Kr):
    """Eigenvalues and M-normalised shapes of ``Kr phi = lam M phi``, batched."""
    L = np.linalg.cholesky(M)
    Li = np.linalg.inv(L)
    A = Li @ Kr @ np.swapaxes(Li, -1, -2)
    lam, U = np.linalg.eigh(0.5 * (A + np.swapaxes(A, -1, -2)))
    phi = np.swapaxes(Li, -1, -2) @ U
    phi /= np.sqrt(np.einsum("vim,vij,vjm->vm", phi, M, phi))[:, None, :]
    return lam, phi


def _damped(M, C, K, phi):
    """The damped root ``s`` matched to each shape (nv, m), by a batched ``eig``."""
    nv, n = M.shape[0], M.shape[1]
    Minv = np.linalg.inv(M)
    A = np.zeros((nv, 2 * n, 2 * n), dtype=complex)
    A[:, :n, n:] = np.eye(n)
    A[:, n:, :n] = -Minv @ K
    A[:, n:, n:] = -Minv @ C
    s, V = np.linalg.eig(A)
    V = V[:, :n]
    upper = s.imag >= -1e-9 * np.abs(s).max(axis=1, keepdims=True)
    MV = M @ V
    num = np.abs(np.einsum("vim,vik->vmk", phi, MV)) ** 2
    den = np.einsum("vim,vim->vm", phi, M @ phi)[:, :, None] * np.real(np.einsum("vik,vik->vk", V.conj(), MV))[:, None]
    mac = np.where(upper[:, None, :], num / den, -1.0)
    pick = np.argmax(mac, axis=2)
    out = np.take_along_axis(s, pick, axis=1)
    for v in np.nonzero([len(set(p)) < len(p) for p in pick])[0]:      # not one root per shape
        rows, cols = linear_sum_assignment(-mac[v])
        out[v, rows] = s[v, cols]
    return out


def variant_modes(vm, body_names) -> VariantModes:
    """The modes of every variant of ``vm`` (rigid bodies only: no massless nodes).

    Parameters
    ----------
    vm : VariantMatrices
    body_names : sequence of str

    Returns
    -------
    VariantModes

    Raises
    ------
    NonFiniteError
        If a frequency is not finite.
    """
    M = np.ascontiguousarray(vm.M)
    K = vm.dc_stiffness()
    C = vm.damping()
    lam, phi = _shapes(M, K.real)
    if not np.any(C) and not np.any(K.imag):
        s = 1j * np.sqrt(np.maximum(lam, 0.0))
    else:
        s = _damped(M, C, K, phi)
    freq = np.abs(s) / (2 * np.pi)
    zeta = np.where(np.abs(s) > 0, -s.real / np.where(np.abs(s) > 0, np.abs(s), 1.0), 0.0)
    zeta = np.where(np.abs(zeta) < 1e-9, 0.0, zeta)
    if not (np.all(np.isfinite(freq)) and np.all(np.isfinite(zeta))):
        raise NonFiniteError("a variant's modes are not finite (masses or stiffnesses beyond double precision?)")
    order = np.argsort(freq, axis=1)
    freq = np.take_along_axis(freq, order, axis=1)
    zeta = np.take_along_axis(zeta, order, axis=1)
    phi = np.take_along_axis(phi, order[:, None, :], axis=2)
    nb = len(body_names)
    e = np.abs(phi * (M @ phi))
    e = e / np.maximum(e.sum(axis=1, keepdims=True), 1e-300)
    energy = np.swapaxes(e, 1, 2).reshape(e.shape[0], e.shape[2], nb, 6)
    index, names = _labels(energy, tuple(body_names))
    return VariantModes(freq, zeta, energy, index, names)


def _labels(energy, body_names):
    """Each mode's label (:func:`label_mode`) as an index into the distinct labels: the
    dominant motions are found for all modes at once; the motion part of a label is made once
    per pair of dominant DOFs, the body part (``" (top 87%)"``) once per body and percentage,
    and the distinct labels are their concatenations (no call per variant)."""
    by_dof = energy.sum(axis=2)
    order = np.argsort(by_dof, axis=-1)[..., ::-1]
    e1 = np.take_along_axis(by_dof, order[..., :1], axis=-1)[..., 0]
    e2 = np.take_along_axis(by_dof, order[..., 1:2], axis=-1)[..., 0]
    two = (e2 >= 0.2 * e1) & (e2 > 0.1)
    share = energy.sum(axis=3)
    body = np.argmax(share, axis=2)
    top_share = np.take_along_axis(share, body[..., None], axis=2)[..., 0]
    pct = np.rint(top_share * 100) if len(body_names) > 1 else 0 * e1
    motion = np.stack([order[..., 0], np.where(two, order[..., 1], -1)], axis=-1).reshape(-1, 2)
    kinds_m, first_m, inv_m = np.unique(motion, axis=0, return_index=True, return_inverse=True)
    en = energy.reshape(-1, *energy.shape[2:])
    motions = [label_mode(en[i], body_names[:1]) for i in first_m]
    if len(body_names) > 1:
        where = np.stack([body, pct.astype(int)], axis=-1).reshape(-1, 2)
        kinds_b, first_b, inv_b = np.unique(where, axis=0, return_index=True, return_inverse=True)
        flat_share = top_share.reshape(-1)
        suffixes = [f" ({body_names[b]} {flat_share[i]:.0%})" for (b, _), i in zip(kinds_b, first_b)]
    else:
        inv_b, suffixes = np.zeros(len(motion), dtype=int), [""]
    code = inv_m.reshape(-1) * len(suffixes) + inv_b.reshape(-1)
    kinds, inverse = np.unique(code, return_inverse=True)
    names = tuple(motions[k // len(suffixes)] + suffixes[k % len(suffixes)] for k in kinds)
    return inverse.reshape(order.shape[:2]), names
