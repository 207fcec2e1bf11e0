"""Time per frequency of the direct solve for stacks of 1, 10 and 100 bodies.

Compared, in one run (medians of several repeats):

* ssstack's direct solve (batched dense LAPACK for small stacks, banded for chains),
* a per-frequency ``numpy.linalg.solve`` loop on the same Z(w),
* python-control's ``frequency_response`` of the same system in first-order form
  (x' = A x + B u with x = [q, q']), which python-control evaluates per frequency.

The stacks are chains of bodies on elastic + viscous springs (constant matrices, so
the first-order form is exact and all three compute the same thing).

Run: ``python benchmarks/bench_frf.py``
"""

from __future__ import annotations

import numpy as np

from _common import box_chain, median_time
from ssstack import assemble, frequency_response


def main():
    import control

    rows = []
    for nb, nf in ((1, 2000), (10, 1000), (100, 200)):
        st = box_chain(nb)
        asm = assemble(st)
        f = np.logspace(-1, 2, nf)
        w = 2 * np.pi * f

        def direct():
            return frequency_response(st, f, assembly=asm).values

        def loop():
            out = []
            for k in range(nf):
                Z = -w[k] ** 2 * asm.M + 1j * w[k] * asm.C + asm.K0
                R = asm.G0[:, [2]] + 1j * w[k] * asm.Gc[:, [2]]
                out.append(asm.S @ np.linalg.solve(Z, R))
            return np.array(out)

        n = asm.n
        Minv = np.linalg.inv(asm.M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ asm.K0.real, -Minv @ asm.C]])
        # ground z enters through K and C: use u = [z_g, z_g'] so B needs no derivative term
        B = np.vstack([np.zeros((n, 2)), Minv @ np.column_stack([asm.G0.real[:, 2], asm.Gc[:, 2]])])
        C = np.hstack([asm.S, np.zeros((1, n))])
        sys_ = control.ss(A, B, C, np.zeros((1, 2)))

        def pyctrl():
            r = control.frequency_response(sys_, w)
            H = np.asarray(r.frdata)  # (1, 2, nf)
            return H[0, 0] + 1j * w * H[0, 1]

        ref = direct()[:, 0, 0]
        np.testing.assert_allclose(loop()[:, 0, 0], ref, rtol=1e-8)
        np.testing.assert_allclose(pyctrl(), ref, rtol=1e-6, atol=1e-12 * np.abs(ref).max())
        reps = 5 if nb < 100 else 3
        t_d = median_time(direct, reps)[1] / nf
        t_l = median_time(loop, reps)[1] / nf
        t_c = median_time(pyctrl, reps)[1] / nf
        rows.append((nb, n, nf, t_d, t_l, t_c))
    print("direct frequency solve: time per frequency (median of repeats), one run")
    print(f"{'bodies':>6} {'DOFs':>5} {'freqs':>6} {'ssstack':>11} {'np loop':>11} {'control':>11} "
          f"{'loop/ssstack':>13} {'control/ssstack':>16}")
    for nb, n, nf, td, tl, tc in rows:
        print(f"{nb:6d} {n:5d} {nf:6d} {td * 1e6:9.1f}us {tl * 1e6:9.1f}us {tc * 1e6:9.1f}us "
              f"{tl / td:13.1f} {tc / td:16.1f}")


if __name__ == "__main__":
    main()
