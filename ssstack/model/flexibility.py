r"""Flexible bodies: the material, damping and cut-off of a body's elastic modes.

A flexible body keeps its six rigid DOFs at its CM (so every spring, sensor and load that
sees it through ``T(r)`` keeps working) and gains one coordinate per free-free elastic mode
up to ``fmax`` (the floating-frame, free-interface modal form): a point of it moves by

.. math:: u(r) = T(r)\, u_{\rm rigid} + \Phi(r)\, q,

with :math:`\Phi` the mass-normalised modes of its finite-element model
(:func:`solids.free_modes`), M-orthogonal to the rigid fields, so the body's mass matrix
is ``diag(M_rigid, I)`` and its stiffness ``diag(0, omega^2)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .errors import StackError

#: The cut-off when none is given: three times the 1 kHz top of ssstack's default band.
DEFAULT_FMAX_HZ = 3000.0


@dataclass(frozen=True)
class Flexibility:
    """The elastic properties of a flexible body.

    Parameters
    ----------
    E : float
        Young's modulus (Pa).
    nu : float
        Poisson's ratio.
    damping_ratio : float
        Modal viscous damping ratio of every elastic mode (exactly realizable).
    eta : float
        Structural loss factor instead (``K (1 + i eta)``); give one of the two.
    fmax : float
        Keep the free-free modes up to this frequency (Hz).
    mesh_size : float or None
        Largest element edge (m); a sixteenth of the body's largest extent if None.
    mesh_divisions : int
        Fewest quadratic elements across each interval between faces.
    """

    E: float
    nu: float
    damping_ratio: float = 0.0
    eta: float = 0.0
    fmax: float = DEFAULT_FMAX_HZ
    mesh_size: float | None = None
    mesh_divisions: int = 2

    def __post_init__(self):
        for name in ("E", "fmax"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v > 0):
                raise StackError(f"flexible.{name} must be positive, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        nu = float(self.nu)
        if not (-1.0 < nu < 0.5):
            raise StackError(f"flexible.nu must be in (-1, 0.5), got {self.nu!r}")
        object.__setattr__(self, "nu", nu)
        for name in ("damping_ratio", "eta"):
            v = float(getattr(self, name))
            if not (math.isfinite(v) and v >= 0):
                raise StackError(f"flexible.{name} must be a finite number >= 0, got {getattr(self, name)!r}")
            object.__setattr__(self, name, v)
        if self.damping_ratio and self.eta:
            raise StackError("flexible: give damping_ratio or eta, not both")
        if self.mesh_size is not None and not (math.isfinite(self.mesh_size) and self.mesh_size > 0):
            raise StackError(f"flexible.mesh.size must be positive, got {self.mesh_size!r}")
        if int(self.mesh_divisions) != self.mesh_divisions or self.mesh_divisions < 1:
            raise StackError(f"flexible.mesh.divisions must be an integer >= 1, got {self.mesh_divisions!r}")

    def to_dict(self) -> dict:
        out = {"E": self.E, "nu": self.nu, "fmax": self.fmax}
        if self.eta:
            out["eta"] = self.eta
        else:
            out["damping_ratio"] = self.damping_ratio
        mesh = {}
        if self.mesh_size is not None:
            mesh["size"] = self.mesh_size
        if self.mesh_divisions != 2:
            mesh["divisions"] = int(self.mesh_divisions)
        if mesh:
            out["mesh"] = mesh
        return out


def shape_blocks(shape, mass: float):
    """The solid blocks of a placed shape, densities scaled so that they weigh ``mass``."""
    from solids import Block

    parts = getattr(shape, "parts", None)
    pieces = [(b, rho) for s, rho in parts for b in s.boxes()] if parts else [(b, 1.0) for b in shape.boxes()]
    volume_mass = sum(rho * float(np.prod(b.size)) for b, rho in pieces)
    scale = mass / volume_mass
    out = []
    for b, rho in pieces:
        c, s = np.asarray(b.center), np.asarray(b.size)
        out.append(Block(tuple(c - s / 2), tuple(c + s / 2), rho * scale))
    return tuple(out)


def body_free_modes(body):
    """The free-free elastic modes of a flexible ``body`` (:class:`solids.FreeModes`), checked against its
    rigid mass properties; cached by the body (a stack's assembly asks for them once per spring end).

    Raises
    ------
    StackError
        The body is not flexible or has no shape, the solver refuses it, or the FE mass, CM or inertia
        differ from the body's.
    """
    return _checked_modes(body)


@lru_cache(maxsize=128)
def _checked_modes(body):
    from solids import free_modes
    from solids.mesh import SolidError

    flex = body.flexible
    if flex is None or body.outline is None:
        raise StackError(f"body '{body.name}': not a flexible body with a shape")
    try:
        fm = free_modes(shape_blocks(body.outline, body.mass), flex.E, flex.nu, flex.fmax,
                        size=flex.mesh_size, divisions=int(flex.mesh_divisions))
    except SolidError as exc:
        raise StackError(f"body '{body.name}': flexible: {exc}") from None
    Mb = body.mass_matrix
    scale = np.abs(Mb).max()
    if not (np.allclose(fm.cm, body.cm, atol=1e-9 * max(1.0, np.abs(fm.cm).max()))
            and np.allclose(fm.rigid_mass, Mb, atol=1e-7 * scale)):
        raise StackError(f"body '{body.name}': flexible: its finite-element mass, CM or inertia differ from the "
                         "body's (a flexible body takes them from its shape; give shape and mass or density only)")
    return fm


def clear_cache() -> None:
    """Forget every body's modes and every solved solid (:func:`solids.modes.clear_cache`)."""
    from solids.modes import clear_cache as clear_solids

    _checked_modes.cache_clear()
    clear_solids()
