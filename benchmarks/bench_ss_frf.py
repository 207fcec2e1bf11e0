"""Frequency response of realizations of growing stacks, in one run.

Stacks: chains of N lead-horseshoe-like bodies on four-pole pads (4 per stage,
like 40m-cubes), realized by ``ssstack.realize``: 24 N states (12 N displacements
and velocities, 12 N Maxwell states). For 1000 and 10000 frequencies:

* ssstack: ``DescriptorSystem.freqresp`` with the realization's elimination plan
  (Maxwell states, then velocities, eliminated exactly; banded solve of the rest);
* python-control: ``control.frequency_response`` of ``to_control()`` (slycot TB05AD:
  one Hessenberg reduction, then O(n^2) per frequency);
* a per-frequency dense solve of (sE - A) X = B;
* the direct second-order solve of the stack (``ssstack.frequency_response``).

Times are medians of repeats; for the slow peers they are measured on fewer
frequencies and fitted as setup + per-frequency cost (stated in the table), since
10000 frequencies of a 2000-state system would take python-control many minutes.
Accuracy of each is checked against the direct solve on a common subset.

Run: ``python benchmarks/bench_ss_frf.py``
"""

from __future__ import annotations

import numpy as np

from _common import chain, median_time
from ssstack import frequency_response, realize

def fitted(fn, nf_small, nf_large, repeats=1):
    """(setup, per-frequency) from timings at two grid sizes."""
    t1 = median_time(lambda: fn(nf_small), repeats)[1]
    t2 = median_time(lambda: fn(nf_large), repeats)[1]
    per = max((t2 - t1) / (nf_large - nf_small), 1e-12)
    return max(t1 - per * nf_small, 0.0), per


def main():
    import control

    print("frequency response of realizations: time (s) for 1000 and 10000 frequencies, ratios to ssstack")
    header = (f"{'states':>6} {'nf':>6} {'ssstack':>9} {'control':>9} {'dense':>9} {'direct':>9} "
              f"{'control/ss':>10} {'dense/ss':>9} {'direct/ss':>9}  max rel err ss, control, dense")
    print(header)
    for nb in (5, 21, 83):
        st = chain(nb)
        sys_ = realize(st)
        ctrl = sys_.to_control()
        n = sys_.order
        f_check = np.logspace(-1, 2.5, 40)
        ref = frequency_response(st, f_check).values
        def err(H):
            m = np.abs(ref) > 1e-9 * np.abs(ref).max(axis=0, keepdims=True)
            return float((np.abs(H - ref)[m] / np.abs(ref)[m]).max())
        e_ss = err(sys_.freqresp(f_check))
        e_ctrl = err(np.asarray(control.frequency_response(ctrl, 2 * np.pi * f_check).frdata).transpose(2, 0, 1))
        def dense(nf):
            for fk in np.logspace(-1, 2.5, nf):
                sys_.C @ np.linalg.solve(2j * np.pi * fk * sys_.E - sys_.A, sys_.B)
        e_dense = err(np.array([sys_.C @ np.linalg.solve(2j * np.pi * fk * sys_.E - sys_.A, sys_.B) + sys_.D
                                for fk in f_check]))
        pyctrl = lambda nf: control.frequency_response(ctrl, 2 * np.pi * np.logspace(-1, 2.5, nf))  # noqa: E731
        c_fit = fitted(pyctrl, 100, 400) if n > 600 else None
        d_fit = fitted(dense, 10, 40) if n > 200 else None
        for nf in (1000, 10000):
            f = np.logspace(-1, 2.5, nf)
            reps = 3 if nf == 1000 else 1
            t_ss = median_time(lambda: sys_.freqresp(f), reps)[1]
            t_dir = median_time(lambda: frequency_response(st, f), reps)[1]
            if c_fit is None and (nf == 1000 or n <= 200):
                t_c, mark_c = median_time(lambda: pyctrl(nf), reps)[1], " "
            else:
                c_fit = c_fit or fitted(pyctrl, 500, 2000)
                t_c, mark_c = c_fit[0] + c_fit[1] * nf, "*"
            if d_fit is None and nf == 1000:
                t_d, mark_d = median_time(lambda: dense(nf), 1)[1], " "
            else:
                d_fit = d_fit or fitted(dense, 100, 400)
                t_d, mark_d = d_fit[0] + d_fit[1] * nf, "*"
            print(f"{n:6d} {nf:6d} {t_ss:9.3f} {t_c:8.3f}{mark_c} {t_d:8.3f}{mark_d} {t_dir:9.3f} "
                  f"{t_c / t_ss:10.1f} {t_d / t_ss:9.1f} {t_dir / t_ss:9.2f}  {e_ss:.1e}, {e_ctrl:.1e}, {e_dense:.1e}")
    print("* fitted as setup + per-frequency cost from shorter runs (a full run would take minutes);"
          " errors against the direct solve where |T| > 1e-9 of its peak (0.1-316 Hz)")


if __name__ == "__main__":
    main()
