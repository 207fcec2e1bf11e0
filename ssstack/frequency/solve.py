r"""The direct frequency solve: the ground truth of ssstack.

At each frequency :math:`Z(\omega) X = R(\omega)` is solved for every
excitation at once, with

.. math:: Z(\omega) = -\omega^2 M + i\omega C + K_0 + \sum_m k_m(\omega) K_m .

Small stacks are solved by one batched dense LAPACK call over all frequencies;
larger ones in band form after a reverse Cuthill–McKee ordering (bodies touch
only their neighbours, so the bandwidth is small), by ``zgbsv`` at ``O(n b^2)``
per frequency (:func:`reduction.solve_sum`). Several stacks of one size (the variants
of a sweep) are solved together by :func:`frequency_responses`.
"""

from __future__ import annotations

import weakref

import numpy as np

from reduction.linsolve import SumSystem, choose, solve_sums
from reduction.threads import one_blas_thread

from ..model.errors import NonFiniteError, UnstableError
from ..model.stack import Stack
from .assembly import Assembly, assemble
from .frf import FRF, signal_units
from .restraint import check_stack
from .structured import solve_structured, structure


def _terms(asm: Assembly, f: np.ndarray):
    w = 2 * np.pi * f
    mats = [asm.M, asm.C, asm.K0, *asm.Km]
    coeffs = [-(w * w), 1j * w, np.ones_like(w), *[m.at(f) for m in asm.models]]
    return mats, np.array(coeffs, dtype=complex)


def choose_method(asm: Assembly) -> str:
    """``"dense"`` for small stacks, ``"banded"`` for larger ones with small bandwidth."""
    return choose([asm.M, asm.C, asm.K0, *asm.Km])


def solve_dofs(asm: Assembly, f_hz, method: str = "auto") -> np.ndarray:
    """DOF responses to every excitation, shape (nf, n, n_exc).

    Parameters
    ----------
    asm : Assembly
    f_hz : array_like
        Frequencies (Hz).
    method : {"auto", "dense", "banded", "structured"}
    """
    return solve_dofs_batch([asm], f_hz, method)[0]


def solve_dofs_batch(asms, f_hz, method: str = "auto") -> list[np.ndarray]:
    """DOF responses of several assemblies (e.g. variants of one stack) at the same
    frequencies: the direct solve, one (nf, n, n_exc) array per assembly.

    This is the one entry point of the direct solve. A stack with flexible bodies is solved by its
    structure (:mod:`ssstack.frequency.structured`) when that is estimated faster, the points it cannot
    vouch for by the dense path; the other dense systems of one size are solved together in batched
    LAPACK calls (each result the same, bit for bit, as that assembly's solve alone).

    Parameters
    ----------
    asms : sequence of Assembly
    f_hz : array_like
        Frequencies (Hz).
    method : {"auto", "dense", "banded", "structured"}
        ``"structured"``: the structured path for every assembly that has the structure, whatever the
        estimate (the others as ``"auto"``).
    """
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    out: list = [None] * len(asms)
    if method in ("auto", "structured") and len(f):
        for i, asm in enumerate(asms):
            st = structure_of(asm)
            if st is not None and (method == "structured" or st.plan.worth_it):
                out[i] = _structured(st, asm, f)
    rest = [i for i, x in enumerate(out) if x is None]
    systems = [_system(asms[i], f) for i in rest]
    try:
        for i, x in zip(rest, solve_sums(systems, "auto" if method == "structured" else method)):
            out[i] = x
    except np.linalg.LinAlgError as exc:
        raise np.linalg.LinAlgError(f"{exc} Hz (a mode with no damping exactly at that frequency?)") from None
    return out


@one_blas_thread
def _structured(st, asm, f):
    try:
        return solve_structured(st, asm, f)[0]
    except np.linalg.LinAlgError as exc:
        raise np.linalg.LinAlgError(f"{exc} Hz (a mode with no damping exactly at that frequency?)") from None


def structure_of(asm: Assembly):
    """The structure of a flexible stack's assembly (:func:`ssstack.frequency.structured.structure`),
    worked out once per assembly; None for the others."""
    key = id(asm)
    hit = _STRUCTURES.get(key)
    if hit is not None and hit[0]() is asm:
        return hit[1]
    st = structure(asm, [name.rsplit(".", 1)[0] for name in asm.dof_names])
    _STRUCTURES[key] = (weakref.ref(asm, lambda _, k=key: _STRUCTURES.pop(k, None)), st)
    return st


_STRUCTURES: dict = {}


class _Excitation:
    """The right-hand sides ``R(f[a:b])`` of one assembly, for :func:`solve_sums`."""

    def __init__(self, asm: Assembly, f: np.ndarray):
        self.asm, self.f = asm, f

    def __call__(self, a: int, b: int) -> np.ndarray:
        return self.asm.excitation_force(self.f[a:b])


def _system(asm: Assembly, f: np.ndarray) -> SumSystem:
    mats, coeffs = _terms(asm, f)
    return SumSystem(mats, coeffs, _Excitation(asm, f), f)


def _frequencies(f_hz) -> np.ndarray:
    f = np.atleast_1d(np.asarray(f_hz, dtype=float))
    if f.ndim != 1 or not np.all(np.isfinite(f)) or np.any(f < 0):
        raise ValueError("frequencies must be finite and >= 0 Hz")
    return f


def _frf(stack: Stack, asm: Assembly, f: np.ndarray, X: np.ndarray) -> FRF:
    """The sensors' responses from the DOF responses ``X``."""
    nf, n, m = X.shape                 # Y (nf, n_sensors, n_exc) by one matrix product for all frequencies
    Y = np.ascontiguousarray((asm.S @ X.transpose(1, 0, 2).reshape(n, nf * m)).reshape(-1, nf, m).transpose(1, 0, 2))
    iw = 2j * np.pi * f
    Y *= iw[:, None, None] ** asm.sensor_power[None, :, None]
    check_finite_response(stack, f, Y)
    out_units, in_units = signal_units(stack)
    aliases = tuple((t.name, t.sensor, t.excitation) for t in stack.tfs)
    return FRF(f, asm.sensor_names, asm.exc_names, Y, stack.name, aliases, out_units, in_units)


def frequency_response(stack: Stack, f_hz, *, method: str = "auto", assembly: Assembly | None = None) -> FRF:
    """Direct frequency solve of ``stack`` from every excitation to every sensor.

    Parameters
    ----------
    stack : Stack
    f_hz : array_like
        Frequencies (Hz), >= 0.
    method : {"auto", "dense", "banded", "structured"}
    assembly : Assembly, optional
        Reuse matrices already assembled.

    Returns
    -------
    FRF
        ``values[k, i, j]`` is sensor ``i`` per unit excitation ``j`` at ``f_hz[k]``;
        declared TFs are available by name (:meth:`FRF.tf`).

    Raises
    ------
    UnrestrainedError, UnstableError
        From :func:`check_solvable`: a body free in some DOF, a negative stiffness or
        damping.
    NonFiniteError
        A matrix or a response that is not finite (never returned as NaN).
    """
    return frequency_responses([stack], f_hz, method=method, assemblies=[assembly])[0]


def frequency_responses(stacks, f_hz, *, method: str = "auto", assemblies=None) -> list[FRF]:
    """:func:`frequency_response` of several stacks (e.g. the variants of a sweep) at the
    same frequencies, solved together by :func:`solve_dofs_batch`.

    Parameters
    ----------
    stacks : sequence of Stack
    f_hz : array_like
        Frequencies (Hz), >= 0.
    method : {"auto", "dense", "banded", "structured"}
    assemblies : sequence of (Assembly or None), optional
        Matrices already assembled (None entries are assembled here).

    Returns
    -------
    list of FRF
    """
    f = _frequencies(f_hz)
    given = list(assemblies) if assemblies is not None else [None] * len(stacks)
    asms = [a if a is not None else assemble(s) for s, a in zip(stacks, given)]
    for s, a in zip(stacks, asms):
        check_solvable(s, a, f)
    X = solve_dofs_batch(asms, f, method)
    return [_frf(s, a, f, x) for s, a, x in zip(stacks, asms, X)]


def check_solvable(stack: Stack, asm: Assembly | None, f) -> None:
    """Refuse a stack the direct solve cannot answer for: the restraint and stability check
    (:func:`ssstack.frequency.restraint.check_stack`), then, on the frequencies ``f``, a frequency-dependent
    stiffness with negative loss or a dynamic stiffness that overflows.

    Parameters
    ----------
    stack : Stack
    asm : Assembly or None
        Its matrices (assembled here if None).
    f : array_like
        The frequencies to be solved (Hz); may be empty.
    """
    asm = assemble(stack) if asm is None else asm
    f = np.atleast_1d(np.asarray(f, dtype=float))
    check_stack(stack, asm)
    if len(f) == 0:
        return
    for model in asm.models:
        k = np.asarray(model.at(f))
        if not np.all(np.isfinite(k)):
            raise NonFiniteError(f"stack '{stack.name}': the stiffness model of {_users(stack, model)} is not "
                                 f"finite at {f[~np.isfinite(k)][0]:g} Hz")
        bad = k.imag < -1e-9 * np.abs(k)
        if np.any(bad):
            raise UnstableError(f"stack '{stack.name}': unstable: the stiffness of {_users(stack, model)} has a "
                                f"negative loss (Im K = {k[bad][0].imag:.4g}) at {f[bad][0]:g} Hz; expected "
                                "Im K >= 0 (a passive spring)")
    wmax = 2 * np.pi * float(np.max(f))
    with np.errstate(over="ignore"):
        big = wmax * wmax * np.abs(np.diag(asm.M))
    if not np.all(np.isfinite(big)):
        i = int(np.argmax(~np.isfinite(big)))
        raise NonFiniteError(f"stack '{stack.name}': body '{stack.bodies[i // 6].name}': its mass or inertia "
                             f"({asm.M[i, i]:.4g}) times (2 pi {np.max(f):g} Hz)^2 overflows double precision")


def _users(stack: Stack, model) -> str:
    names = [s.name for s in stack.springs if any(a.stiffness == model for a in s.axes)]
    return "spring(s) " + ", ".join(f"'{n}'" for n in names[:5]) + (" ..." if len(names) > 5 else "")


def check_finite_response(stack: Stack, f: np.ndarray, Y: np.ndarray) -> None:
    """Raise :class:`NonFiniteError` if any response is NaN or infinite (an overflow in the solve)."""
    ok = np.isfinite(Y)
    if not np.all(ok):
        k = int(np.nonzero(~ok.reshape(len(f), -1).all(axis=1))[0][0])
        raise NonFiniteError(f"stack '{stack.name}': the direct solve gives non-finite responses at {f[k]:g} Hz "
                             "(masses, inertias or stiffnesses beyond double precision?)")


def residual(asm: Assembly, f_hz, X) -> np.ndarray:
    """Relative residual ``||Z X - R|| / (||Z|| ||X|| + ||R||)`` at each frequency."""
    Z = asm.dynamic_stiffness(f_hz)
    R = asm.excitation_force(f_hz)
    r = np.linalg.norm(Z @ X - R, axis=(1, 2))
    scale = np.linalg.norm(Z, axis=(1, 2)) * np.linalg.norm(X, axis=(1, 2)) + np.linalg.norm(R, axis=(1, 2))
    return r / scale
