"""Flexible bodies: speed of the body finite elements and of the flexible stack's direct solve.

1. The 40 m lead horseshoe (40m-cubes-flexible) meshed at three sizes (the last ~20 000 DOF): mesh,
   assembly (tensor-product box elements) and the free-free modes to 2 kHz (shift-invert Lanczos),
   with the first modes, for the mesh-convergence table of docs/flexible-bodies.md. The issue's
   target: ~20 000 DOF to modes in <= 30 s on 2 cores.
2. The flexible stack's FRF (500 frequencies, every excitation) against the rigid 40m-cubes', given the
   model (matrices assembled), and separately the model build (stack file to matrices: with the body FE
   cached by geometry, as every build after the first in a session, and the first build solving it),
   interleaved repeat by repeat, with the ratio and the solve path each stack took; the flexible FRF also
   by the structured path on one thread and by the dense LU (the path before the structured one), its
   agreement with the dense LU, the floor of the dense solve (one batched LU of the flexible size) and
   body-block elimination (an alternative evaluated before, :func:`block_chain_floor`).

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_flexible.py`` (a few minutes; on a loaded
machine BLAS threads oversubscribe the cores and Lanczos slows 2-3x).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np
from _common import median_time

from reduction.linsolve import FACTOR_ONCE_N
from ssstack import example, frequency_response
from ssstack.frequency.assembly import assemble
from ssstack.frequency.solve import choose_method, solve_dofs, structure_of

IN = 0.0254


def fe_table():
    st = example("40m-cubes-flexible")
    b = st.body("horseshoe1")
    print("| mesh (edge, divisions) | FE DOFs | time s | first 8 free modes (Hz) |")
    print("|---|---|---|---|")
    for n, div in ((8, 1), (16, 2), (28, 2)):
        bb = replace(b, flexible=replace(b.flexible, mesh_size=11 * IN / n, mesh_divisions=div))
        t0 = time.perf_counter()
        fm = bb.free_modes()
        dt = time.perf_counter() - t0
        print(f"| outer/{n}, {div} | {fm.n_dofs} | {dt:.1f} | {', '.join(f'{x:.1f}' for x in fm.frequency_hz[:8])} |")


def _build(name: str, fresh: bool):
    """Load the stack and assemble its matrices; ``fresh``: with the body FE cache cleared first (the first
    build of a session), else from the cache (every later build)."""
    if fresh:
        from ssstack.model.flexibility import clear_cache

        clear_cache()
    st = example(name)
    return st, assemble(st)


def _frf_runs(built, f, repeats):
    """The timed runs, interleaved repeat by repeat: each stack's FRF by the default path, the flexible one
    also by the structured path on one thread and by the dense LU (the path before), and the model builds."""
    from reduction import lowrank

    names = list(built)
    runs = {(names[0], "frf"): {}, (names[1], "frf"): {}, (names[1], "one thread"): {"THREAD_WORK": np.inf},
            (names[1], "dense"): {"method": "dense"}}
    t = {k: [] for k in [*runs, *((n, "build") for n in names), *((n, "fresh") for n in names)]}
    for _ in range(repeats):
        for (n, kind), opt in runs.items():
            st, asm = built[n]
            saved = lowrank.THREAD_WORK
            lowrank.THREAD_WORK = opt.get("THREAD_WORK", saved)
            t0 = time.perf_counter()
            frequency_response(st, f, assembly=asm, method=opt.get("method", "auto"))
            t[n, kind].append(time.perf_counter() - t0)
            lowrank.THREAD_WORK = saved
            if kind == "frf":
                t1 = time.perf_counter()
                _build(n, False)
                t[n, "build"].append(time.perf_counter() - t1)
    for n in names:
        t0 = time.perf_counter()
        _build(n, True)
        t[n, "fresh"].append(time.perf_counter() - t0)
    return {k: float(np.median(v)) for k, v in t.items()}


def frf_table(repeats: int = 15):
    """The FRF given the model (matrices assembled), and the model build, for both stacks, interleaved
    repeat by repeat (rigid, flexible, ...) so that a changing load hits both alike; the flexible stack
    also by the structured path on one thread and by the dense LU."""
    f = np.logspace(-1, 3, 500)
    names = ("40m-cubes", "40m-cubes-flexible")
    built = {n: _build(n, False) for n in names}
    for n in names:                                  # the compiled kernels loaded (numba's cache) before timing
        frequency_response(*built[n][:1], f, assembly=built[n][1])
    med = _frf_runs(built, f, repeats)
    print(f"\n| stack | DOFs | solve path | FRF given the model s (500 freq., median of {repeats}) "
          "| model build s (FE cached) | first build s (FE solved) |")
    print("|---|---|---|---|---|---|")
    for n in names:
        print(f"| {n} | {built[n][0].n_dofs} | {solve_path(built[n][1], len(f))} | {med[n, 'frf']:.4f} "
              f"| {med[n, 'build']:.4f} | {med[n, 'fresh']:.2f} |")
    rig, flex = names
    r = med[flex, "frf"] / med[rig, "frf"]
    print(f"\nFRF flexible / rigid: {r:.2f}x (target <= 2x); model build (cached) flexible / rigid: "
          f"{med[flex, 'build'] / med[rig, 'build']:.1f}x")
    print(f"the flexible FRF by the structured path on one thread: {med[flex, 'one thread']:.4f} s "
          f"({med[flex, 'one thread'] / med[rig, 'frf']:.2f}x the rigid); by the dense LU (the path before): "
          f"{med[flex, 'dense']:.4f} s ({med[flex, 'dense'] / med[rig, 'frf']:.2f}x)")
    st, asm = built[flex]
    Y = frequency_response(st, f, assembly=asm).values
    Yd = frequency_response(st, f, assembly=asm, method="dense").values
    peak = np.abs(Yd).max(axis=0)
    scale = np.where(peak < 1e-9 * peak.max(axis=0), peak.max(axis=0), peak)
    print(f"structured against dense: {np.max(np.abs(Y - Yd).max(axis=0) / scale):.1e} of each TF's peak "
          "(a TF that vanishes by symmetry: of its excitation's largest response)")
    n1 = built[flex][0].n_dofs
    Z = np.random.default_rng(0).standard_normal((len(f), n1, n1)) * (1 + 1j)
    R = np.ones((len(f), n1, 3), complex)
    _, lu = median_time(lambda: np.linalg.solve(Z, R), repeats)
    print(f"one batched dense LU solve of {len(f)} {n1}x{n1} complex systems alone: {lu:.4f} s "
          f"({lu / med[rig, 'frf']:.1f}x the rigid stack's whole FRF)")
    X, tb = median_time(lambda: block_chain_floor(st, asm, f), repeats)
    Xd = solve_dofs(asm, f, "dense")
    print(f"body-block elimination (chain, low-rank couplings, no refinement step) of {flex}: {tb:.4f} s "
          f"({tb / med[rig, 'frf']:.1f}x the rigid FRF; differs from the direct solve by "
          f"{np.max(np.abs(X - Xd)) / np.max(np.abs(Xd)):.1e} of its largest response)")


def solve_path(asm, nf: int = 500) -> str:
    """The direct solve's path for these matrices (:func:`ssstack.frequency.solve.choose_method`, or the
    structured path of a flexible stack)."""
    from reduction import lowrank

    s = structure_of(asm)
    if s is not None and s.plan.worth_it:
        threads = lowrank.cores() if s.plan.work * nf > lowrank.THREAD_WORK else 1
        return (f"structured: {len(s.plan.elim)} elastic modes onto {len(s.plan.arrays.apos)} spring axes, "
                f"L D L^T of {sum(s.plan.groups)} unknowns (~{s.plan.work:.0f} multiply-adds per frequency "
                f"with the residuals, dense LU ~{s.plan.dense_work:.0f}), {threads} thread(s)")
    m = choose_method(asm)
    if m == "banded":
        return "banded (zgbsv after RCM)"
    return "dense, " + ("one LU per frequency, reused by the refinement" if asm.n >= FACTOR_ONCE_N
                        else "batched LAPACK solves")


def _basis(A: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the column space of ``A`` (SVD, round-off singular values dropped)."""
    u, s, _ = np.linalg.svd(A, full_matrices=False)
    return u[:, s > s[0] * 1e-13 * max(A.shape)] if len(s) and s[0] > 0 else u[:, :0]


def block_chain_floor(stack, asm, f):
    """The evaluated alternative to the dense solve: block elimination along a chain of bodies (the top
    body first), each body's block (6 rigid + its elastic DOFs) solved by one batched LAPACK call for all
    frequencies together with its coupling to the body below, compressed to its rank (an SVD of the terms'
    coupling blocks). Without the refinement step the direct solve makes (which would need a second pass):
    the floor of that approach. Chains only (each body coupled to the next one only)."""
    w = 2 * np.pi * f
    mats = [asm.M, asm.C, asm.K0, *asm.Km]
    C = np.array([-(w * w), 1j * w, np.ones_like(w), *[m.at(f) for m in asm.models]], dtype=complex).T
    groups = [np.r_[6 * i:6 * i + 6, stack.elastic_offset.get(b.name, 0) + np.arange(b.n_modes)]
              for i, b in enumerate(stack.bodies)]
    R, nf = asm.excitation_force(f), len(f)

    def block(a, b):
        return (C @ np.array([A[np.ix_(a, b)].ravel() for A in mats])).reshape(nf, len(a), len(b))

    W, cpl = [], []               # eliminated blocks' solutions [Z_bb^-1 V, Z_bb^-1 R_b], couplings (U, B, V)
    Zs, Rs = block(groups[-1], groups[-1]), R[:, groups[-1]]
    for k in range(len(groups) - 1, 0, -1):
        lo, hi = groups[k - 1], groups[k]
        U = _basis(np.hstack([A[np.ix_(lo, hi)] for A in mats]))
        V = _basis(np.hstack([A[np.ix_(lo, hi)].T for A in mats]))
        B = (C @ np.array([(U.T @ A[np.ix_(lo, hi)] @ V).ravel() for A in mats])).reshape(nf, U.shape[1], -1)
        Wk = np.linalg.solve(Zs, np.concatenate([np.broadcast_to(V, (nf,) + V.shape), Rs], axis=2))
        WV, WR = Wk[:, :, :V.shape[1]], Wk[:, :, V.shape[1]:]
        Zs = block(lo, lo) - U @ (B @ (V.T @ WV) @ B.transpose(0, 2, 1)) @ U.T
        Rs = R[:, lo] - U @ (B @ (V.T @ WR))
        W.append((WV, WR))
        cpl.append((U, B))
    X = np.empty((nf, asm.n, R.shape[2]), dtype=complex)
    X[:, groups[0]] = np.linalg.solve(Zs, Rs)
    for k, ((WV, WR), (U, B)) in enumerate(zip(W[::-1], cpl[::-1]), start=1):
        X[:, groups[k]] = WR - WV @ (B.transpose(0, 2, 1) @ (U.T @ X[:, groups[k - 1]]))
    return X


if __name__ == "__main__":
    fe_table()
    frf_table()
