"""Rigid-body kinematics of small motions.

The six DOFs of a body are the translations of its centre of mass and the
small rotations about the global axes, in the order ``x, y, z, rx, ry, rz``.
"""

from __future__ import annotations

import numpy as np

DOF_NAMES = ("x", "y", "z", "rx", "ry", "rz")
AXIS_VECTORS = {
    "x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0),
    "+x": (1.0, 0.0, 0.0), "+y": (0.0, 1.0, 0.0), "+z": (0.0, 0.0, 1.0),
    "-x": (-1.0, 0.0, 0.0), "-y": (0.0, -1.0, 0.0), "-z": (0.0, 0.0, -1.0),
}


def skew(r) -> np.ndarray:
    """The cross-product matrix: ``skew(r) @ v == np.cross(r, v)``."""
    x, y, z = r
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def point_kinematics(r) -> np.ndarray:
    """3x6 map from a body's DOFs to the displacement of a point.

    Parameters
    ----------
    r : array_like, shape (3,)
        The point relative to the body's reference (its CM).

    Returns
    -------
    ndarray, shape (3, 6)
        ``u = t + theta x r = [I, -skew(r)] q``.
    """
    T = np.zeros((3, 6))
    T[:, :3] = np.eye(3)
    T[:, 3:] = -skew(r)
    return T


def check_frame(rows, tol: float = 1e-9) -> np.ndarray:
    """Check that ``rows`` (local axes as rows, in global coordinates) form a
    right-handed orthonormal frame; return the matrix whose *columns* are the
    local axes.

    Raises
    ------
    ValueError
        If the frame is not orthonormal or not right-handed.
    """
    R = np.asarray(rows, dtype=float)
    if R.shape != (3, 3):
        raise ValueError("a frame is 3 rows of 3 numbers (the local x, y, z axes)")
    if not np.allclose(R @ R.T, np.eye(3), atol=tol):
        raise ValueError("the frame's rows must be orthonormal unit vectors")
    if np.linalg.det(R) < 0:
        raise ValueError("the frame must be right-handed (det = +1)")
    return R.T


def unit_vector(v, what: str = "direction") -> tuple[float, float, float]:
    """Normalise a direction; raise ValueError for a zero vector."""
    a = np.asarray(v, dtype=float)
    n = float(np.linalg.norm(a))
    if a.shape != (3,) or not np.isfinite(n) or n == 0.0:
        raise ValueError(f"the {what} must be a non-zero 3-vector")
    return tuple(float(c) for c in a / n)
