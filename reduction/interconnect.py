r"""Interconnections of descriptor systems: the lower linear fractional transformation and feedback.

Both work on the matrices ``E, A, B, C, D`` of any objects that carry them (a
:class:`~reduction.descriptor.DescriptorSystem`, or a :class:`Realization`) and return a
:class:`Realization`; the caller names the signals. :func:`feedback` is the lower LFT of an
augmented plant, so one implementation closes every loop.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import scipy.linalg


class Realization(NamedTuple):
    """The matrices of ``E x' = A x + B u, y = C x + D u``."""

    E: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray


def lft(plant, controller, n_w: int, n_z: int) -> Realization:
    r"""The lower LFT :math:`F_l(P, K)`: the plant's inputs ``[w, u]`` and outputs ``[z, y]``,
    closed by ``u = K y``.

    Parameters
    ----------
    plant, controller : objects with ``E, A, B, C, D``
        ``controller`` maps the plant's last ``p - n_z`` outputs to its last ``m - n_w`` inputs.
    n_w, n_z : int
        The number of exogenous inputs ``w`` and of performance outputs ``z``.

    Returns
    -------
    Realization
        From ``w`` to ``z``; states: the plant's, then the controller's.

    Raises
    ------
    numpy.linalg.LinAlgError
        If the algebraic loop ``I - D_K D_yu`` is singular.
    """
    E, A, B, C, D = plant.E, plant.A, plant.B, plant.C, plant.D
    B1, B2 = B[:, :n_w], B[:, n_w:]
    C1, C2 = C[:n_z], C[n_z:]
    D11, D12, D21, D22 = D[:n_z, :n_w], D[:n_z, n_w:], D[n_z:, :n_w], D[n_z:, n_w:]
    Ek, Ak, Bk, Ck, Dk = controller.E, controller.A, controller.B, controller.C, controller.D
    if Dk.shape != (B2.shape[1], C2.shape[0]):
        raise ValueError(f"lft: the controller must map the plant's {C2.shape[0]} measurements to its "
                         f"{B2.shape[1]} controls, not {Dk.shape[1]} to {Dk.shape[0]}")
    try:
        Q = np.linalg.inv(np.eye(Dk.shape[0]) - Dk @ D22)
    except np.linalg.LinAlgError:
        raise np.linalg.LinAlgError("the algebraic loop (I - D_K D_yu) is singular") from None
    QDk = Q @ Dk
    # u = Q (Ck xk + Dk C2 x + Dk D21 w);  y = C2 x + D21 w + D22 u
    Ux, Uk, Uw = QDk @ C2, Q @ Ck, QDk @ D21
    Yx, Yk, Yw = C2 + D22 @ Ux, D22 @ Uk, D21 + D22 @ Uw
    Acl = np.block([[A + B2 @ Ux, B2 @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.vstack([B1 + B2 @ Uw, Bk @ Yw])
    Ccl = np.hstack([C1 + D12 @ Ux, D12 @ Uk])
    return Realization(scipy.linalg.block_diag(E, Ek), Acl, Bcl, Ccl, D11 + D12 @ Uw)


def feedback(system, other, sign: float = -1.0) -> Realization:
    """Close the loop ``u = r + sign * other(y)`` around ``system``; inputs ``r``, outputs ``y``.

    The lower LFT of the plant ``[y; y] = [G G; G G] [r; v]`` (its input is ``u = r + v``)
    with ``v = sign * other(y)``.

    Raises
    ------
    ValueError
        If ``other`` does not map ``system``'s outputs to its inputs.
    numpy.linalg.LinAlgError
        If the algebraic loop ``I - sign D2 D1`` is singular.
    """
    p, m = system.D.shape
    if other.D.shape != (m, p):
        raise ValueError("feedback: the controller must map this system's outputs to its inputs")
    B, C, D = system.B, system.C, system.D
    augmented = Realization(system.E, system.A, np.hstack([B, B]), np.vstack([C, C]), np.block([[D, D], [D, D]]))
    signed = Realization(other.E, other.A, other.B, sign * other.C, sign * other.D)
    try:
        return lft(augmented, signed, m, p)
    except np.linalg.LinAlgError:
        raise np.linalg.LinAlgError("feedback: the algebraic loop (I - sign D2 D1) is singular") from None
