"""Complex stiffness models of springs and elastomer pads.

Sign convention: a harmonic relative displacement ``d exp(i w t)`` across a
spring needs the force ``K(w) d exp(i w t)``; a passive spring has
``Im K(w) >= 0`` for ``w > 0``. Stiffnesses are in N/m (or N m/rad), frequencies
in Hz, ``s`` in rad/s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


class StiffnessModel:
    """Base class: a complex stiffness as a function of frequency."""

    kind = "abstract"

    #: True when the stiffness does not depend on frequency.
    is_constant = False

    def at(self, f_hz) -> np.ndarray:
        """Complex stiffness at frequencies ``f_hz`` (Hz), same shape as the input."""
        raise NotImplementedError

    def dc(self) -> complex:
        """The stiffness at f = 0 (the seed's "DC properties")."""
        return complex(np.asarray(self.at(np.array([0.0])))[0])

    def scaled(self, factor: float) -> "StiffnessModel":
        """The same model with its stiffness multiplied by ``factor``."""
        raise NotImplementedError

    def to_dict(self) -> dict:
        """A dictionary of SI numbers that :func:`elastomers.serialize.model_from_dict` reads back exactly."""
        raise NotImplementedError


@dataclass(frozen=True)
class Constant(StiffnessModel):
    """A real or complex constant stiffness."""

    value: complex

    kind = "constant"
    is_constant = True

    def __post_init__(self):
        v = complex(self.value)
        if not np.isfinite(v):
            raise ValueError("a stiffness must be finite")
        object.__setattr__(self, "value", v)

    def at(self, f_hz):
        f = np.asarray(f_hz, dtype=float)
        return np.full(f.shape, self.value, dtype=complex)

    def k(self, s):
        """``k(s)`` at complex ``s`` (rad/s)."""
        return np.full(np.shape(s), self.value, dtype=complex)

    def dc(self):
        return self.value

    def scaled(self, factor):
        return Constant(self.value * factor)

    def to_dict(self):
        if self.value.imag == 0.0:
            return {"model": "constant", "re": self.value.real}
        return {"model": "constant", "re": self.value.real, "im": self.value.imag}


@dataclass(frozen=True)
class FrequencyTable(StiffnessModel):
    """A complex stiffness tabulated at frequencies, linearly interpolated.

    Real and imaginary parts are interpolated separately between rows, as the
    seed's MATLAB code does; beyond the last row the last value is held (the
    seed's Table 1 repeats its 300 Hz row at 1000 Hz, which reads the same way),
    and below the first row the first value is held.

    Parameters
    ----------
    freq_hz : tuple of float
        Strictly increasing, non-negative frequencies (Hz).
    re, im : tuple of float
        Real and imaginary parts of the stiffness (N/m) at each row.
    """

    freq_hz: tuple[float, ...]
    re: tuple[float, ...]
    im: tuple[float, ...]

    kind = "table"

    def __post_init__(self):
        f = np.asarray(self.freq_hz, dtype=float)
        if f.ndim != 1 or len(f) < 1:
            raise ValueError("a stiffness table needs at least one row")
        if len(self.re) != len(f) or len(self.im) != len(f):
            raise ValueError(f"a stiffness table needs as many re and im values as frequencies ({len(f)})")
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(self.re)) and np.all(np.isfinite(self.im))):
            raise ValueError("a stiffness table must hold finite numbers")
        if np.any(f < 0):
            raise ValueError("table frequencies must be >= 0 Hz")
        bad = np.nonzero(np.diff(f) <= 0)[0]
        if len(bad):
            i = int(bad[0]) + 1
            raise ValueError(f"table frequencies must be strictly increasing (row {i}: "
                             f"{f[i]:g} Hz after {f[i - 1]:g} Hz)")
        for name in ("freq_hz", "re", "im"):
            object.__setattr__(self, name, tuple(float(v) for v in getattr(self, name)))

    def at(self, f_hz):
        f = np.asarray(f_hz, dtype=float)
        re = np.interp(np.abs(f), self.freq_hz, self.re)
        im = np.interp(np.abs(f), self.freq_hz, self.im)
        return re + 1j * np.sign(np.where(f == 0, 1.0, f)) * im

    def scaled(self, factor):
        return FrequencyTable(self.freq_hz, tuple(v * factor for v in self.re),
                              tuple(v * factor for v in self.im))

    def to_dict(self):
        return {"model": "table", "freq_hz": list(self.freq_hz), "re": list(self.re),
                "im": list(self.im)}


@dataclass(frozen=True)
class FourPole(StiffnessModel):
    r"""The four-pole (standard linear solid) elastomer model of the 40 m report.

    A spring ``k1`` in parallel with a spring ``k2`` in series with a dashpot ``c``:

    .. math:: k(s) = k_1 + \frac{k_2 c s}{k_2 + c s}

    so ``k(0) = k1``, ``k(inf) = k1 + k2``, and the Maxwell branch relaxes at
    ``s = -k2 / c``.

    Parameters
    ----------
    k1, k2 : float
        Stiffnesses (N/m), ``k1 >= 0``, ``k2 > 0``.
    c : float
        Dashpot (N s/m), ``c > 0``.
    """

    k1: float
    k2: float
    c: float

    kind = "four-pole"

    def __post_init__(self):
        for name in ("k1", "k2", "c"):
            v = float(getattr(self, name))
            if not np.isfinite(v):
                raise ValueError(f"four-pole {name} must be finite")
            object.__setattr__(self, name, v)
        if self.k1 < 0 or self.k2 <= 0 or self.c <= 0:
            raise ValueError("a four-pole model needs k1 >= 0, k2 > 0 and c > 0")

    def k(self, s):
        """``k(s)`` at complex ``s`` (rad/s)."""
        s = np.asarray(s, dtype=complex)
        return self.k1 + self.k2 * self.c * s / (self.k2 + self.c * s)

    def at(self, f_hz):
        return self.k(2j * np.pi * np.asarray(f_hz, dtype=float))

    def dc(self):
        return complex(self.k1)

    @property
    def corner_hz(self) -> float:
        """Frequency of the Maxwell branch's relaxation, ``k2 / (2 pi c)``."""
        return self.k2 / (2 * np.pi * self.c)

    def scaled(self, factor):
        return FourPole(self.k1 * factor, self.k2 * factor, self.c * factor)

    def to_dict(self):
        return {"model": "four-pole", "k1": self.k1, "k2": self.k2, "c": self.c}


@dataclass(frozen=True)
class DampingScaled(StiffnessModel):
    """A model whose dissipative (imaginary) part is multiplied by ``factor`` at every
    frequency, its storage (real) part unchanged: damping higher or lower than modelled.

    Parameters
    ----------
    base : StiffnessModel
    factor : float
        Positive.
    """

    base: StiffnessModel
    factor: float
    kind = "damping-scaled"

    def __post_init__(self):
        f = float(self.factor)
        if not (np.isfinite(f) and f > 0):
            raise ValueError(f"damping factor must be positive, got {self.factor!r}")
        object.__setattr__(self, "factor", f)

    @property
    def is_constant(self):
        return self.base.is_constant

    def at(self, f_hz):
        k = np.asarray(self.base.at(f_hz), dtype=complex)
        return k.real + 1j * self.factor * k.imag

    def dc(self):
        k = complex(self.base.dc())
        return complex(k.real, self.factor * k.imag)

    def scaled(self, factor):
        return DampingScaled(self.base.scaled(factor), self.factor)

    def to_dict(self):
        return {"model": "damping-scaled", "factor": self.factor, "base": self.base.to_dict()}

