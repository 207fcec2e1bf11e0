"""Solid shapes: volume, centroid and inertia, for bodies and for drawing.

A shape is placed in global coordinates. Its mass distribution is uniform
unless a :class:`Composite` gives its parts different densities.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def _box_inertia(size, mass) -> np.ndarray:
    a, b, c = size
    return mass / 12.0 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])


def _parallel_axis(inertia_cm, mass, offset) -> np.ndarray:
    d = np.asarray(offset, dtype=float)
    return inertia_cm + mass * (np.dot(d, d) * np.eye(3) - np.outer(d, d))


@dataclass(frozen=True)
class Box:
    """A rectangular block (a plate is a thin box).

    Parameters
    ----------
    size : tuple of 3 floats
        Edge lengths along x, y, z (m).
    center : tuple of 3 floats
        Its centre (m).
    """

    size: tuple[float, float, float]
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if len(self.size) != 3 or any(not (s > 0) for s in self.size):
            raise ValueError("a box needs three positive edge lengths")

    def boxes(self) -> tuple["Box", ...]:
        """The boxes this shape is made of (for drawing)."""
        return (self,)

    def mass_properties(self, density: float):
        """Mass, centroid and inertia about the centroid for a uniform ``density``."""
        volume = float(np.prod(self.size))
        mass = density * volume
        return mass, np.asarray(self.center, float), _box_inertia(self.size, mass)

    def to_dict(self) -> dict:
        return {"type": "box", "size": list(self.size), "center": list(self.center)}


@dataclass(frozen=True)
class Horseshoe:
    """Three sides of a square: a U-shaped mass, its CM off the square's centre.

    Parameters
    ----------
    outer : float
        Side of the square (m).
    width : float
        Width of each arm (m).
    thickness : float
        Thickness along z (m).
    open : str
        The open side: ``"+x"``, ``"-x"``, ``"+y"`` or ``"-y"``.
    center : tuple of 3 floats
        Centre of the enclosing square block (m).
    """

    outer: float
    width: float
    thickness: float
    open: str = "+x"
    center: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not (self.outer > 0 and self.thickness > 0 and 0 < self.width < self.outer / 2):
            raise ValueError("a horseshoe needs outer > 0, thickness > 0 and 0 < width < outer/2")
        if self.open not in ("+x", "-x", "+y", "-y"):
            raise ValueError("a horseshoe's open side is one of '+x', '-x', '+y', '-y'")

    def boxes(self) -> tuple[Box, ...]:
        L, w, t = self.outer, self.width, self.thickness
        cx, cy, cz = self.center
        sign = 1.0 if self.open[0] == "+" else -1.0
        arm_len = L - w
        # in a frame where the open side is +u (u = x or y), v the other axis
        base = ((-sign) * (L - w) / 2, 0.0, w, L)        # (u centre, v centre, u size, v size)
        arm1 = (sign * w / 2, (L - w) / 2, arm_len, w)
        arm2 = (sign * w / 2, -(L - w) / 2, arm_len, w)
        out = []
        for uc, vc, us, vs in (base, arm1, arm2):
            if self.open[1] == "x":
                out.append(Box((us, vs, t), (cx + uc, cy + vc, cz)))
            else:
                out.append(Box((vs, us, t), (cx + vc, cy + uc, cz)))
        return tuple(out)

    def mass_properties(self, density: float):
        return Composite(tuple((b, density) for b in self.boxes())).mass_properties(1.0)

    def to_dict(self) -> dict:
        return {"type": "horseshoe", "outer": self.outer, "width": self.width,
                "thickness": self.thickness, "open": self.open, "center": list(self.center)}


@dataclass(frozen=True)
class Composite:
    """Several shapes, each with its own density (kg/m^3), as one rigid body."""

    parts: tuple[tuple[object, float], ...]

    def __post_init__(self):
        if not self.parts:
            raise ValueError("a composite needs at least one part")

    def boxes(self) -> tuple[Box, ...]:
        return tuple(b for shape, _ in self.parts for b in shape.boxes())

    def mass_properties(self, scale: float = 1.0):
        """Mass, centroid and inertia about it; part densities are multiplied by ``scale``."""
        pieces = [shape.mass_properties(rho * scale) for shape, rho in self.parts]
        mass = sum(p[0] for p in pieces)
        cm = sum(p[0] * p[1] for p in pieces) / mass
        inertia = sum(_parallel_axis(p[2], p[0], p[1] - cm) for p in pieces)
        return mass, cm, inertia

    def to_dict(self) -> dict:
        return {"type": "composite",
                "parts": [dict(shape.to_dict(), density=rho) for shape, rho in self.parts]}


def mass_properties(shape, *, mass: float | None = None, density: float | None = None):
    """Mass, CM and inertia tensor at the CM of a placed shape.

    Give the total ``mass`` (the shape's mass distribution is scaled to it) or a
    uniform ``density``; a :class:`Composite` carries part densities already.
    """
    if mass is None and density is None and not isinstance(shape, Composite):
        raise ValueError("give the body's mass or density")
    base = 1.0 if density is None else density
    with np.errstate(all="ignore"):
        m0, cm, inertia = shape.mass_properties(base)
        if mass is not None:
            inertia = inertia * (mass / m0)
            m0 = mass
    if not (np.isfinite(m0) and np.all(np.isfinite(cm)) and np.all(np.isfinite(inertia)) and m0 > 0):
        raise ValueError("the shape's mass, CM or inertia is not finite (sizes or density out of range)")
    return float(m0), cm, inertia
