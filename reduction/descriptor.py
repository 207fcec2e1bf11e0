r"""Descriptor state-space systems :math:`E x' = A x + B u,\; y = C x + D u`.

python-control has no descriptor systems; stacks need them (massless nodes make
``E`` singular). The frequency response :math:`C (sE - A)^{-1} B + D` is computed
exactly by :func:`reduction.linsolve.solve_sum`: dense batched LAPACK for small
systems, band LU after a reverse Cuthill–McKee ordering for chains.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
import scipy.linalg

from . import interconnect
from .linsolve import choose, solve_sum
from .structured import Elimination


def e_condition(E) -> float:
    """The condition number of ``E`` (inf when singular): exact for a diagonal ``E``, else LAPACK's
    1-norm estimate from one LU factorization (an SVD of a 1000-state ``E`` costs as much as
    a Schur form)."""
    E = np.asarray(E, float)
    d = np.diag(E)
    if np.count_nonzero(E) == np.count_nonzero(d):          # every nonzero on the diagonal
        ad = np.abs(d)
        return float(ad.max() / ad.min()) if ad.min() > 0 else float("inf")
    lu, piv, info = scipy.linalg.lapack.dgetrf(E)
    if info > 0:
        return float("inf")
    rcond, _ = scipy.linalg.lapack.dgecon(lu, np.abs(E).sum(axis=0).max(), norm="1")
    return float(1.0 / rcond) if rcond > 0 else float("inf")


@dataclass(frozen=True)
class Verification:
    """How a system was checked against a reference frequency response.

    Attributes
    ----------
    reference : str
        What it was compared with (e.g. ``"direct solve of 'stack'"``).
    max_error : float
        Max over the TFs and the grid of ``|H - H_ref| / max_f |H_ref|`` (each TF against
        its own peak).
    at_hz : float
        Where that maximum is.
    at : str
        Which TF (``"output/input"``).
    tolerance : float
    fmin_hz, fmax_hz : float
        The check band.
    n_points : int
        Frequencies checked.
    ok : bool
        ``max_error <= tolerance``.
    """

    reference: str
    max_error: float
    at_hz: float
    at: str
    tolerance: float
    fmin_hz: float
    fmax_hz: float
    n_points: int
    ok: bool

    def to_json(self) -> dict:
        return {"reference": self.reference, "max_error": float(self.max_error), "at_hz": float(self.at_hz),
                "at": self.at, "tolerance": float(self.tolerance), "fmin_hz": float(self.fmin_hz),
                "fmax_hz": float(self.fmax_hz), "n_points": int(self.n_points), "ok": bool(self.ok)}

    @classmethod
    def from_json(cls, d: dict) -> "Verification":
        return cls(str(d["reference"]), float(d["max_error"]), float(d["at_hz"]), str(d["at"]),
                   float(d["tolerance"]), float(d["fmin_hz"]), float(d["fmax_hz"]), int(d["n_points"]),
                   bool(d["ok"]))

    def __str__(self) -> str:
        return (f"max error vs {self.reference} {self.max_error:.3g} (of each TF's peak) at {self.at_hz:.4g} Hz "
                f"in {self.at}; {self.n_points} frequencies {self.fmin_hz:.3g}-{self.fmax_hz:.3g} Hz; "
                f"tolerance {self.tolerance:.3g}: {'ok' if self.ok else 'EXCEEDED'}")


class AlgebraicStatesEliminated(UserWarning):
    """Issued by :meth:`DescriptorSystem.to_control` when it eliminated algebraic states."""


def _frozen(a, shape, name):
    a = np.array(a, dtype=float)
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {a.shape}")
    if not np.isfinite(a.sum()) and not np.isfinite(a).all():   # a finite sum: all entries are finite
        raise ValueError(f"{name} must be finite")
    a.setflags(write=False)
    return a


def _names(names, n, prefix):
    if names is None:
        return tuple(f"{prefix}{i}" for i in range(n))
    names = names if type(names) is tuple and all(type(x) is str for x in names) else tuple(str(x) for x in names)
    if len(names) != n:
        raise ValueError(f"expected {n} {prefix} names, got {len(names)}")
    if len(set(names)) != n:
        raise ValueError(f"{prefix} names must be unique")
    return names


@dataclass(frozen=True, eq=False)
class DescriptorSystem:
    """An immutable descriptor system with named states, inputs and outputs.

    Parameters
    ----------
    E, A : (n, n) arrays
    B : (n, m) array
    C : (p, n) array
    D : (p, m) array
    states, inputs, outputs : sequences of str, optional
    plan : sequence of (rows, states) pairs, optional
        An elimination plan for fast frequency responses: stage by stage, states
        and the equations that pivot on them (e.g. the elastomers' internal
        states, then the momenta, of a realized stack); see
        :mod:`reduction.structured`. It changes no result, only the speed.
    verification : Verification, optional
        How this system was checked against a reference (not part of equality; a
        system derived from it, e.g. by :meth:`select`, drops it).
    """

    E: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple = None
    inputs: tuple = None
    outputs: tuple = None
    plan: tuple = ()
    verification: Verification | None = field(default=None, compare=False)

    def __post_init__(self):
        A = np.asarray(self.A)
        if A.ndim != 2 or A.shape[0] != A.shape[1]:
            raise ValueError("A must be square")
        n = A.shape[0]
        D = np.atleast_2d(np.asarray(self.D, dtype=float))
        p, m = D.shape
        object.__setattr__(self, "E", _frozen(self.E, (n, n), "E"))
        object.__setattr__(self, "A", _frozen(A, (n, n), "A"))
        object.__setattr__(self, "B", _frozen(np.asarray(self.B, dtype=float).reshape(-1, m) if n == 0 else self.B, (n, m), "B"))
        object.__setattr__(self, "C", _frozen(np.asarray(self.C, dtype=float).reshape(p, -1) if n == 0 else self.C, (p, n), "C"))
        object.__setattr__(self, "D", _frozen(D, (p, m), "D"))
        object.__setattr__(self, "states", _names(self.states, n, "x"))
        object.__setattr__(self, "inputs", _names(self.inputs, m, "u"))
        object.__setattr__(self, "outputs", _names(self.outputs, p, "y"))
        plan = tuple((tuple(int(i) for i in rows), tuple(int(i) for i in cols))
                     for rows, cols in (self.plan or ()) if len(cols))
        for key in (0, 1):
            flat = [i for stage in plan for i in stage[key]]
            if any(not 0 <= i < n for i in flat) or len(set(flat)) != len(flat):
                raise ValueError("plan: indices out of range or repeated")
        if any(len(r) != len(c) for r, c in plan):
            raise ValueError("plan: each stage pairs as many rows as states")
        object.__setattr__(self, "plan", plan)
        if self.verification is not None and not isinstance(self.verification, Verification):
            raise ValueError("verification must be a Verification")

    def with_verification(self, verification: "Verification | None") -> "DescriptorSystem":
        """The same system carrying ``verification``."""
        return replace(self, verification=verification)

    # -- sizes -----------------------------------------------------------------
    @property
    def order(self) -> int:
        return self.A.shape[0]

    @property
    def shape(self) -> tuple[int, int]:
        """(number of outputs, number of inputs)."""
        return self.D.shape

    @property
    def algebraic_states(self) -> tuple[str, ...]:
        """States whose column of E is zero (they have no derivative anywhere)."""
        cols = np.nonzero(~np.any(self.E != 0, axis=0))[0]
        return tuple(self.states[i] for i in cols)

    @property
    def e_invertible(self) -> bool:
        if self.order == 0:
            return True
        return e_condition(self.E) < 1e12

    # -- analysis ---------------------------------------------------------------
    def freqresp(self, f_hz, method: str = "auto") -> np.ndarray:
        """Exact frequency response ``C (i w E - A)^-1 B + D``, shape (nf, p, m).

        Parameters
        ----------
        f_hz : array_like
            Frequencies in Hz.
        method : {"auto", "structured", "dense", "banded"}
            ``"auto"`` eliminates the stages of :attr:`plan` when there is one
            (``"structured"``), else takes the band solver when the pencil has a
            small bandwidth after reverse Cuthill–McKee ordering, else dense batched LAPACK.
            All are exact to round-off (the band and dense solvers with one step
            of iterative refinement). (A
            modal sum is faster for dense systems but loses the small entries of a
            response — low-frequency cross-couplings — to cancellation between modes;
            it is not offered.)
        """
        return self._response(f_hz, method, self.C) + self.D

    def state_response(self, f_hz, method: str = "auto") -> np.ndarray:
        """The states per unit input, ``(i w E - A)^-1 B``, shape (nf, n, m); methods as
        :meth:`freqresp`."""
        return self._response(f_hz, method, None)

    def _response(self, f_hz, method: str, C):
        """``C (i w E - A)^-1 B`` (the states when ``C`` is None)."""
        f = np.atleast_1d(np.asarray(f_hz, dtype=float))
        s = 2j * np.pi * f
        if method == "auto":
            method = "structured" if self.plan else choose([self.E, self.A], small=40)
        if method == "structured":
            if not self.plan:
                raise ValueError("the structured method needs an elimination plan")
            # in chunks of frequencies, so that the temporaries stay in cache
            rows = self.order if C is None else C.shape[0]
            X = np.empty((len(f), rows, self.B.shape[1]), dtype=complex)
            step = max(64, int(2**22 // max(self.order * max(self.B.shape[1], 1), 1)))
            for a in range(0, len(f), step):
                X[a:a + step] = self._elimination.solve(s[a:a + step], labels=f[a:a + step], C=C)
            return X
        X = solve_sum([self.E, self.A], np.array([s, -np.ones_like(s)]), self.B, method, labels=f)
        return X if C is None else np.einsum("pn,fnm->fpm", C, X)

    @cached_property
    def _elimination(self) -> Elimination:
        """The stages of :attr:`plan` eliminated once (independent of the frequencies; the
        matrices are read-only, so it stays valid) and reused by every structured response."""
        return Elimination(self.E, self.A, self.B, self.plan)

    def poles(self) -> np.ndarray:
        """Finite generalized eigenvalues of (A, E), rad/s, sorted by magnitude."""
        alpha, beta = scipy.linalg.eig(self.A, self.E, right=False, homogeneous_eigvals=True)
        scale = max(np.abs(self.A).max(), 1e-300) / max(np.abs(self.E).max(), 1e-300)
        finite = np.abs(beta) * 1e10 * scale > np.abs(alpha)
        p = alpha[finite] / beta[finite]
        return p[np.argsort(np.abs(p))]

    def is_stable(self) -> bool:
        """All finite poles in the open left half plane."""
        p = self.poles()
        return bool(np.all(p.real < 0))

    def dc_gain(self) -> np.ndarray:
        """``C (-A)^-1 B + D`` (the response at s = 0)."""
        try:
            return self.C @ np.linalg.solve(-self.A, self.B) + self.D
        except np.linalg.LinAlgError:
            raise np.linalg.LinAlgError("A is singular: the system has a pole at s = 0") from None

    # -- building -----------------------------------------------------------------
    def select(self, inputs=None, outputs=None) -> "DescriptorSystem":
        """The subsystem from the named inputs to the named outputs."""
        ii = self._index(self.inputs, inputs, "input")
        oo = self._index(self.outputs, outputs, "output")
        return DescriptorSystem(self.E, self.A, self.B[:, ii], self.C[oo], self.D[np.ix_(oo, ii)],
                                self.states, [self.inputs[i] for i in ii], [self.outputs[i] for i in oo],
                                self.plan)

    @staticmethod
    def _index(names, wanted, what):
        if wanted is None:
            return list(range(len(names)))
        if isinstance(wanted, str):
            wanted = [wanted]
        out = []
        for w in wanted:
            if w not in names:
                raise KeyError(f"no {what} '{w}' (there are: {', '.join(names)})")
            out.append(names.index(w))
        return out

    def series(self, other: "DescriptorSystem") -> "DescriptorSystem":
        """``other`` after ``self``: ``self``'s outputs drive ``other``'s inputs."""
        if self.shape[0] != other.shape[1]:
            raise ValueError(f"series: {self.shape[0]} outputs cannot drive {other.shape[1]} inputs")
        n1, n2 = self.order, other.order
        E = scipy.linalg.block_diag(self.E, other.E)
        A = np.block([[self.A, np.zeros((n1, n2))], [other.B @ self.C, other.A]])
        B = np.vstack([self.B, other.B @ self.D])
        C = np.hstack([other.D @ self.C, other.C])
        return DescriptorSystem(E, A, B, C, other.D @ self.D, _prefixed(self, other), self.inputs, other.outputs)

    def feedback(self, other: "DescriptorSystem", sign: float = -1.0) -> "DescriptorSystem":
        """Close the loop ``u = r + sign * other(y)``; inputs ``r``, outputs ``y``
        (:func:`reduction.interconnect.feedback`)."""
        E, A, B, C, D = interconnect.feedback(self, other, sign)
        return DescriptorSystem(E, A, B, C, D, _prefixed(self, other), self.inputs, self.outputs)

    # -- python-control -------------------------------------------------------------
    def eliminate_algebraic(self):
        """Eliminate the algebraic states (zero columns of E, solved from the zero rows).

        Returns
        -------
        (DescriptorSystem, tuple of str)
            A system with invertible E and the names of the eliminated states.
        """
        zero_rows = np.nonzero(~np.any(self.E != 0, axis=1))[0]
        zero_cols = np.nonzero(~np.any(self.E != 0, axis=0))[0]
        if len(zero_cols) == 0 and self.e_invertible:
            return self, ()
        if len(zero_rows) != len(zero_cols):
            raise ValueError("E is singular but not of the form [[E11, 0], [E21, 0]] with as many zero rows "
                             "as zero columns; cannot eliminate the algebraic states")
        r1 = np.setdiff1d(np.arange(self.order), zero_rows)
        c1 = np.setdiff1d(np.arange(self.order), zero_cols)
        A22 = self.A[np.ix_(zero_rows, zero_cols)]
        if np.linalg.cond(A22) > 1e12:
            raise ValueError("the algebraic part is singular (index > 1): cannot eliminate "
                             + ", ".join(self.states[i] for i in zero_cols))
        # x2 = -A22^-1 (A21 x1 + B2 u)
        T = -np.linalg.solve(A22, self.A[np.ix_(zero_rows, c1)])
        U = -np.linalg.solve(A22, self.B[zero_rows])
        A12 = self.A[np.ix_(r1, zero_cols)]
        A = self.A[np.ix_(r1, c1)] + A12 @ T
        B = self.B[r1] + A12 @ U
        C2 = self.C[:, zero_cols]
        C = self.C[:, c1] + C2 @ T
        D = self.D + C2 @ U
        E = self.E[np.ix_(r1, c1)]
        red = DescriptorSystem(E, A, B, C, D, [self.states[i] for i in c1], self.inputs, self.outputs)
        if not red.e_invertible:
            raise ValueError("E is still singular after eliminating the algebraic states")
        return red, tuple(self.states[i] for i in zero_cols)

    def to_control(self):
        """A ``control.StateSpace`` (``E^-1`` applied by solving, never formed).

        When E is singular, the algebraic states are eliminated first and an
        :class:`AlgebraicStatesEliminated` warning names them.
        """
        import control

        sys_, gone = self.eliminate_algebraic()
        if gone:
            warnings.warn(f"eliminated {len(gone)} algebraic states: {', '.join(gone)}",
                          AlgebraicStatesEliminated, stacklevel=2)
        A = np.linalg.solve(sys_.E, sys_.A)
        B = np.linalg.solve(sys_.E, sys_.B)
        return control.ss(A, B, sys_.C, sys_.D, states=list(sys_.states), inputs=list(sys_.inputs),
                          outputs=list(sys_.outputs))

    @classmethod
    def from_control(cls, sys_) -> "DescriptorSystem":
        """From a ``control.StateSpace`` (E = I), keeping its signal names."""
        n = sys_.nstates
        names = lambda attr, k: [str(x) for x in getattr(sys_, attr)] if hasattr(sys_, attr) else None  # noqa: E731
        return cls(np.eye(n), sys_.A, sys_.B, sys_.C, sys_.D, names("state_labels", n),
                   names("input_labels", 0), names("output_labels", 0))

    # -- files -------------------------------------------------------------------------
    def to_npz(self, path) -> None:
        """Write ``E, A, B, C, D, states, inputs, outputs`` (no pickle needed to read),
        and the plan as ``elimination_stage`` (stage of each state, -1 if kept) and
        ``pivot_row`` (the equation that gives it), and the :attr:`verification` as JSON
        text ``verification_json``."""
        import json
        import io
        from pathlib import Path

        stage = np.full(self.order, -1, dtype=int)      # per state: its stage
        pivot_row = np.full(self.order, -1, dtype=int)  # per state: the row that gives it
        for k, (rows, cols) in enumerate(self.plan):
            stage[list(cols)] = k
            pivot_row[list(cols)] = rows
        buf = io.BytesIO()      # serialise first: a failure never leaves a partial file
        np.savez(buf, E=self.E, A=self.A, B=self.B, C=self.C, D=self.D,
                 states=np.array(self.states, dtype=str), inputs=np.array(self.inputs, dtype=str),
                 outputs=np.array(self.outputs, dtype=str), elimination_stage=stage, pivot_row=pivot_row,
                 **({"verification_json": np.array(json.dumps(self.verification.to_json()))}
                    if self.verification is not None else {}))
        Path(path).write_bytes(buf.getvalue())

    @classmethod
    def from_npz(cls, path) -> "DescriptorSystem":
        import json

        with np.load(path, allow_pickle=False) as z:
            ver = None
            if "verification_json" in z.files:
                ver = Verification.from_json(json.loads(str(z["verification_json"])))
            plan = ()
            if "elimination_stage" in z.files and "pivot_row" in z.files:
                st, pr = z["elimination_stage"], z["pivot_row"]
                plan = tuple((tuple(pr[st == k]), tuple(np.nonzero(st == k)[0]))
                             for k in range(int(st.max(initial=-1)) + 1))
            return cls(z["E"], z["A"], z["B"], z["C"], z["D"], list(z["states"]), list(z["inputs"]),
                       list(z["outputs"]), plan, ver)


def _prefixed(a, b):
    names = [f"1.{s}" for s in a.states] + [f"2.{s}" for s in b.states]
    return names
