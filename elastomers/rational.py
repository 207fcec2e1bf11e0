r"""Rational stiffness models in pole-residue form.

.. math:: K(s) = d + e\,s + \sum_i \frac{r_i}{s - p_i}

with real ``d, e`` and poles/residues real or in complex-conjugate pairs (both
members listed), ``s`` in rad/s. Such a model has an exact finite-dimensional
realization, so stacks with fitted springs become state-space systems.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .models import StiffnessModel


def _pairs_ok(p, r, tol=1e-9):
    """Complex poles come in conjugate pairs with conjugate residues."""
    p, r = np.asarray(p, complex), np.asarray(r, complex)
    used = np.zeros(len(p), bool)
    for i in range(len(p)):
        if used[i]:
            continue
        if abs(p[i].imag) <= tol * max(abs(p[i]), 1e-300):
            if abs(r[i].imag) > tol * max(abs(r[i]), 1e-300):
                return False
            used[i] = True
            continue
        cands = [j for j in range(len(p)) if not used[j] and j != i and
                 abs(p[j] - np.conj(p[i])) <= tol * abs(p[i]) and abs(r[j] - np.conj(r[i])) <= tol * max(abs(r[i]), 1e-300)]
        if not cands:
            return False
        used[i] = used[cands[0]] = True
    return True


@dataclass(frozen=True)
class RationalStiffness(StiffnessModel):
    """``K(s) = d + e s + sum r_i / (s - p_i)``.

    Parameters
    ----------
    d : float
        Constant term (N/m).
    e : float
        Coefficient of ``s`` (a viscous damper, N s/m), >= 0 for passivity.
    poles, residues : tuple of complex
        Real, or complex-conjugate pairs listed both.
    """

    d: float
    e: float
    poles: tuple
    residues: tuple

    kind = "rational"

    def __post_init__(self):
        p = tuple(complex(x) for x in self.poles)
        r = tuple(complex(x) for x in self.residues)
        if len(p) != len(r):
            raise ValueError("a rational stiffness needs as many residues as poles")
        if not all(np.isfinite(x) for x in p + r) or not np.isfinite(self.d) or not np.isfinite(self.e):
            raise ValueError("a rational stiffness must be finite")
        if not _pairs_ok(p, r):
            raise ValueError("complex poles and residues must come in conjugate pairs")
        object.__setattr__(self, "poles", p)
        object.__setattr__(self, "residues", r)
        object.__setattr__(self, "d", float(self.d))
        object.__setattr__(self, "e", float(self.e))

    def k(self, s):
        """``K(s)`` at complex ``s`` (rad/s)."""
        s = np.asarray(s, dtype=complex)
        out = self.d + self.e * s
        for p, r in zip(self.poles, self.residues):
            out = out + r / (s - p)
        return out

    def at(self, f_hz):
        return self.k(2j * np.pi * np.asarray(f_hz, dtype=float))

    def dc(self):
        return complex(self.k(0.0))

    @property
    def order(self) -> int:
        return len(self.poles)

    @property
    def stable(self) -> bool:
        return all(p.real < 0 for p in self.poles)

    def scaled(self, factor):
        return RationalStiffness(self.d * factor, self.e * factor, self.poles,
                                 tuple(r * factor for r in self.residues))

    def to_dict(self):
        return {"model": "rational", "d": self.d, "e": self.e,
                "poles": [[p.real, p.imag] for p in self.poles],
                "residues": [[r.real, r.imag] for r in self.residues]}

    def realization(self):
        """A real state-space ``(A, b, c)`` with ``K(s) = d + e s + c (sI - A)^-1 b``.

        Real poles give 1x1 blocks; a conjugate pair ``p, r`` gives the 2x2 block
        ``[[Re p, Im p], [-Im p, Re p]]`` with ``b = [2, 0]`` and ``c = [Re r, Im r]``.
        """
        A, b, c = [], [], []
        done = set()
        for i, (p, r) in enumerate(zip(self.poles, self.residues)):
            if i in done:
                continue
            if p.imag == 0:
                A.append(np.array([[p.real]]))
                b.append(np.array([1.0]))
                c.append(np.array([r.real]))
                done.add(i)
                continue
            j = next(j for j in range(len(self.poles)) if j not in done and j != i
                     and np.isclose(self.poles[j], np.conj(p), rtol=1e-9, atol=0))
            done.update((i, j))
            if p.imag < 0:
                p, r = np.conj(p), np.conj(r)
            A.append(np.array([[p.real, p.imag], [-p.imag, p.real]]))
            b.append(np.array([2.0, 0.0]))
            c.append(np.array([r.real, r.imag]))
        if not A:
            return np.zeros((0, 0)), np.zeros(0), np.zeros(0)
        from scipy.linalg import block_diag

        return block_diag(*A), np.concatenate(b), np.concatenate(c)
