"""A designed controller ``u = K (y + n)``: its state space, signal names and frequency response."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reduction.descriptor import DescriptorSystem

from ..model.errors import SsstackError


class ControlDesignError(SsstackError, RuntimeError):
    """No stabilising controller was found, or the design destabilises the full model."""


@dataclass(frozen=True)
class Controller:
    """A designed controller ``u = K (y + n)``: state space with signal names."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple
    outputs: tuple
    structure: str = ""
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def system(self) -> DescriptorSystem:
        n = self.order
        return DescriptorSystem(np.eye(n), self.A, self.B, self.C, self.D, [f"k{i}" for i in range(n)],
                                self.inputs, self.outputs)

    def response(self, f_hz) -> np.ndarray:
        """``K(i w)``, shape (nf, nu, ny)."""
        w = 2 * np.pi * np.asarray(f_hz, float)
        n = self.order
        if n == 0:
            return np.broadcast_to(self.D, (len(w),) + self.D.shape).astype(complex)
        X = np.linalg.solve(1j * w[:, None, None] * np.eye(n) - self.A, self.B[None])
        return self.C @ X + self.D

    def to_npz(self, path) -> None:
        import io
        from pathlib import Path

        buf = io.BytesIO()
        np.savez(buf, A=self.A, B=self.B, C=self.C, D=self.D, inputs=np.array(self.inputs, dtype=str),
                 outputs=np.array(self.outputs, dtype=str), structure=np.array(self.structure))
        Path(path).write_bytes(buf.getvalue())


def realized(ctrl, x, inputs=(), outputs=(), structure: str = "") -> Controller:
    """The :class:`Controller` of structure ``ctrl`` (filters or state space) at parameters ``x``."""
    A, B, C, D = ctrl.realization(x)
    return Controller(A, B, C, D, inputs, outputs, structure, x)
