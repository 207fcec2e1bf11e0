"""Flexible bodies: speed of the body finite elements and of the flexible stack's direct solve.

1. The 40 m lead horseshoe (40m-cubes-flexible) meshed at three sizes (the last ~20 000 DOF): mesh,
   assembly (tensor-product box elements) and the free-free modes to 2 kHz (shift-invert Lanczos),
   with the first modes, for the mesh-convergence table of docs/flexible-bodies.md. The issue's
   target: ~20 000 DOF to modes in <= 30 s on 2 cores.
2. The flexible stack's FRF (500 frequencies, every excitation) against the rigid 40m-cubes', given the
   model (matrices assembled), and separately the model build (stack file to matrices: with the body FE
   cached by geometry, as every build after the first in a session, and the first build solving it),
   interleaved repeat by repeat; and the floor of the dense solve: one batched LU of the flexible size.

Run: ``OPENBLAS_NUM_THREADS=1 python benchmarks/bench_flexible.py`` (a few minutes; on a loaded
machine BLAS threads oversubscribe the cores and Lanczos slows 2-3x).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from _common import median_time
from ssstack import example, frequency_response
from ssstack.frequency.assembly import assemble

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


def frf_table(repeats: int = 5):
    """The FRF given the model (matrices assembled), and the model build, for both stacks, interleaved
    repeat by repeat (rigid, flexible, rigid, ...) so that a changing load hits both alike."""
    f = np.logspace(-1, 3, 500)
    names = ("40m-cubes", "40m-cubes-flexible")
    built = {n: _build(n, False) for n in names}
    t = {(n, k): [] for n in names for k in ("frf", "build", "fresh")}
    for _ in range(repeats):
        for n in names:
            st, asm = built[n]
            t0 = time.perf_counter()
            frequency_response(st, f, assembly=asm)
            t1 = time.perf_counter()
            _build(n, False)
            t[n, "frf"].append(t1 - t0)
            t[n, "build"].append(time.perf_counter() - t1)
    for n in names:
        t0 = time.perf_counter()
        _build(n, True)
        t[n, "fresh"].append(time.perf_counter() - t0)
    med = {k: float(np.median(v)) for k, v in t.items()}
    print(f"\n| stack | DOFs | FRF given the model s (500 freq., median of {repeats}) | model build s (FE cached) "
          "| first build s (FE solved) |")
    print("|---|---|---|---|---|")
    for n in names:
        print(f"| {n} | {built[n][0].n_dofs} | {med[n, 'frf']:.4f} | {med[n, 'build']:.4f} | {med[n, 'fresh']:.2f} |")
    r = med[names[1], "frf"] / med[names[0], "frf"]
    print(f"\nFRF flexible / rigid: {r:.1f}x (target <= 2x); model build (cached) flexible / rigid: "
          f"{med[names[1], 'build'] / med[names[0], 'build']:.1f}x")
    n1 = built[names[1]][0].n_dofs
    Z = np.random.default_rng(0).standard_normal((len(f), n1, n1)) * (1 + 1j)
    R = np.ones((len(f), n1, 3), complex)
    _, lu = median_time(lambda: np.linalg.solve(Z, R), repeats)
    print(f"one batched dense LU solve of {len(f)} {n1}x{n1} complex systems alone: {lu:.4f} s "
          f"({lu / med[names[0], 'frf']:.1f}x the rigid stack's whole FRF)")


if __name__ == "__main__":
    fe_table()
    frf_table()
