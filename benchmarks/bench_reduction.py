"""The linear-systems core against SLICOT, in one run (issue 24): balanced truncation, the
H-infinity norm and the realization's frequency response.

Rows:

* balanced truncation of the fitted ``mit-stack-a`` realization (1092 states) to 20, of the SLICOT
  benchmark models CD player (120 states, to 20) and ISS 1R (270, to 26; ``benchmarks/data``) and of
  ``40m-cubes`` (72, to 20) — slycot AB09AD (square root, no equilibration) against
  ``balanced_truncation(check=False)`` (the reduction alone: the reduced model, the Hankel singular
  values and the bound, what AB09AD gives) and ``balanced_truncation`` (with the error check: the
  achieved H-infinity error, its round-off floor and the bound's uncertainty); pyMOR's BTReductor
  where pyMOR is installed (it is not a dependency). AB09AD gets ``E^-1 A`` computed outside its
  timing; ours is timed on the descriptor system as given.
* the H-infinity norm of ``40m-cubes`` (72 states): slycot AB13DD against ``hinf_norm``;
* the frequency response of the fitted ``mit-stack-a`` realization at 1000 frequencies:
  python-control's ``frequency_response``, the direct solve of the same fitted stack
  (``ssstack.frequency_response``) and ``DescriptorSystem.freqresp`` (which sets up its
  elimination on the first call and keeps it: the repeats time the kept one, and the row also
  gives the first call of a fresh copy); the largest difference
  of each from the direct solve, relative to each TF's peak (a TF that vanishes by symmetry:
  to 1e-8 of the largest TFs of its sensor and excitation, as the realization check).

Peer and ours are timed interleaved, repeat by repeat, and the medians are reported (the machine
is shared: single runs are noisy). The compiled kernels (numba, ``cache=True``) are loaded, or on
the very first run compiled, by one call before the rows, timed and printed: what a library user
pays once per process; the rows time the calls after it.

Run: ``python benchmarks/bench_reduction.py [repeats]`` (default 5).
"""

from __future__ import annotations

import os

# one BLAS thread each (peer and ours alike): the 2 cores are shared, and competing BLAS thread
# pools made both sides 10-100x slower in trial runs; set OPENBLAS_NUM_THREADS to override
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import dataclasses  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import scipy.io  # noqa: E402
import scipy.sparse  # noqa: E402

from reduction.balanced import balanced_truncation, error_system
from reduction.descriptor import DescriptorSystem
from reduction.modal_peaks import kernel as modal_kernel
from reduction.norms import hinf_norm, hinf_norm_ab13dd
from ssstack import example, frequency_response, realize
from ssstack.statespace.fitted import fit_springs

DATA = Path(__file__).resolve().parent / "data"


def slicot_model(name: str) -> DescriptorSystem:
    """A SLICOT benchmark model from ``benchmarks/data`` (``E = I``)."""
    d = scipy.io.loadmat(DATA / f"{name}.mat")
    A, B, C, D = (d[k].toarray() if scipy.sparse.issparse(d[k]) else np.asarray(d[k], float) for k in "ABCD")
    return DescriptorSystem(np.eye(A.shape[0]), A, B, C, D, None,
                            [f"u{i}" for i in range(B.shape[1])], [f"y{i}" for i in range(C.shape[0])])


def ab09ad(std, order):
    """AB09AD on ``std = (A, B, C, D, inputs, outputs)`` (standard form)."""
    import slycot

    A, B, C, D, ins, outs = std
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    nr, Ar, Br, Cr, hsv = slycot.ab09ad("C", "B", "N", n, m, p, A.copy(), B.copy(), C.copy(), nr=order)
    return DescriptorSystem(np.eye(nr), Ar[:nr, :nr], Br[:nr], Cr[:, :nr], D, None, ins, outs), hsv


def pymor_bt(sys_, order):
    import scipy.sparse as sp
    from pymor.models.iosys import LTIModel
    from pymor.reductors.bt import BTReductor

    fom = LTIModel.from_matrices(sp.csc_matrix(sys_.A), np.array(sys_.B), np.array(sys_.C), np.array(sys_.D),
                                 sp.csc_matrix(sys_.E))
    A, B, C, D, E = BTReductor(fom).reduce(r=order).to_matrices()
    return DescriptorSystem(np.eye(A.shape[0]) if E is None else E, A, B, C, sys_.D, None, sys_.inputs, sys_.outputs)


def interleaved(fns, repeats):
    """Median seconds of each function, called in turn ``repeats`` times; the last results."""
    times = [[] for _ in fns]
    out = [None] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            out[k] = fn()
            times[k].append(time.perf_counter() - t0)
    return [float(np.median(t)) for t in times], out


def have_pymor() -> bool:
    try:
        from pymor.core.logger import set_log_levels
    except ImportError:
        return False
    set_log_levels({"pymor": "WARNING"})
    return True


def bt_row(label, sys_, order, repeats, pymor):
    std = (np.linalg.solve(sys_.E, sys_.A), np.linalg.solve(sys_.E, sys_.B), np.array(sys_.C), np.array(sys_.D),
           sys_.inputs, sys_.outputs)
    (t_ab, t_alone, t_check), (ab, alone, res) = interleaved(
        [lambda: ab09ad(std, order), lambda: balanced_truncation(sys_, order=order, check=False),
         lambda: balanced_truncation(sys_, order=order)], repeats)
    red_ab, hsv_ab = ab
    err_ab = hinf_norm(error_system(sys_, red_ab))[0]
    big = hsv_ab > 1e-6 * hsv_ab[0]
    hsv_diff = float(np.max(np.abs(res.hsv[big] / hsv_ab[big] - 1)))
    t_py, e_py = float("nan"), "-"
    if pymor:
        t0 = time.perf_counter()
        try:
            red_py = pymor_bt(sys_, order)
            e_py = f"{hinf_norm(error_system(sys_, red_py))[0]:.4g}" if red_py.is_stable() else "unstable"
        except Exception as exc:          # report, do not hide
            e_py = f"failed ({type(exc).__name__})"
        t_py = time.perf_counter() - t0
    print(f"| BT {label} ({sys_.order} -> {order}) | AB09AD {t_ab:.3f} s | {t_alone:.3f} s ({t_alone / t_ab:.2f}x) | "
          f"{t_check:.3f} s ({t_check / t_ab:.2f}x) | error {res.achieved_error:.6g} (AB09AD {err_ab:.6g}), "
          f"bound {res.bound:.4g}, guaranteed {res.bound_guaranteed}, HSV rel. diff {hsv_diff:.1e}"
          + (f"; pyMOR {t_py:.2f} s, error {e_py}" if pymor else "") + " |")


def hinf_row(label, sys_, repeats):
    (t_ab, t_ours), ((g_ab, f_ab), (g, f)) = interleaved([lambda: hinf_norm_ab13dd(sys_), lambda: hinf_norm(sys_)],
                                                        repeats)
    s_at_ab = np.linalg.svd(sys_.freqresp([f_ab], "dense")[0], compute_uv=False)[0]
    print(f"| H-inf {label} ({sys_.order} states) | AB13DD {t_ab:.4f} s | {t_ours:.4f} s ({t_ours / t_ab:.2f}x) | | "
          f"ours {g:.10g} at {f:.6g} Hz; AB13DD {g_ab:.10g} at {f_ab:.6g} Hz (exact sigma_max there "
          f"{s_at_ab:.10g}); (ours - AB13DD) / AB13DD = {(g - g_ab) / g_ab:.1e} |")


def frf_row(label, stack, sys_, repeats):
    import control

    f = np.logspace(-1, 2.5, 1000)
    fresh = dataclasses.replace(sys_)     # no elimination kept yet: the first call sets it up
    t0 = time.perf_counter()
    fresh.freqresp(f)
    t_first = time.perf_counter() - t0
    ctrl = sys_.to_control()
    (t_c, t_dir, t_ss), (Hc, ref, H) = interleaved(
        [lambda: control.frequency_response(ctrl, 2 * np.pi * f), lambda: frequency_response(stack, f),
         lambda: sys_.freqresp(f)], repeats)
    peak = np.abs(ref.values).max(axis=0)
    # each TF against its peak; one that vanishes by symmetry against 1e-8 of the geometric mean
    # of the largest TF of its sensor and of its excitation (as the realization check does)
    scale = np.maximum(peak, 1e-8 * np.sqrt(np.outer(peak.max(axis=1), peak.max(axis=0))))
    err = float(np.max(np.abs(H - ref.values) / scale))
    Hc = np.asarray(Hc.frdata).transpose(2, 0, 1)
    err_c = float(np.max(np.abs(Hc - ref.values) / scale))
    print(f"| FRF {label} ({sys_.order} states, 1000 f) | python-control {t_c:.3f} s; direct solve {t_dir:.3f} s | "
          f"{t_ss:.3f} s ({t_ss / t_dir:.2f}x the direct solve; python-control / ours = {t_c / t_ss:.1f}; "
          f"first call, elimination set up: {t_first:.3f} s) | | "
          f"max |H - H_direct| / peak: ours {err:.1e}, python-control {err_c:.1e} |")


def main():
    repeats = int(sys.argv[1]) if len(sys.argv) > 1 else 5
    mit = fit_springs(example("mit-stack-a"))[0]
    mit_sys = realize(mit)
    cubes = realize(example("40m-cubes"))
    pymor = have_pymor()
    t0 = time.perf_counter()
    balanced_truncation(cubes, order=20)            # loads (or compiles) the numba kernels, once
    first = time.perf_counter() - t0
    print(f"medians of {repeats} interleaved repeats; ratios are ours / peer; the first call in this process "
          f"(numba kernels {'loaded from their cache or compiled' if modal_kernel() else 'absent: numpy'}) took "
          f"{first:.2f} s, not in the rows")
    print("| workload | peer | ssstack (reduction alone) | ssstack (with error check) | results |")
    print("|---|---|---|---|---|")
    bt_row("fitted mit-stack-a", mit_sys, 20, repeats, pymor)
    bt_row("SLICOT CD player", slicot_model("CDplayer"), 20, max(repeats, 11), pymor)
    bt_row("SLICOT ISS 1R", slicot_model("iss"), 26, max(repeats, 11), pymor)
    bt_row("40m-cubes", cubes, 20, max(repeats, 21), pymor)
    hinf_row("40m-cubes", cubes, max(repeats, 21))
    frf_row("fitted mit-stack-a", mit, mit_sys, repeats)


if __name__ == "__main__":
    main()
