"""Rational fits of stiffness tables: ssstack against scikit-rf and scipy's AAA, in one run.

Data: the VITON table (Table 1 of isolation-stack-modeling.txt, rows above 0 Hz, as
scikit-rf needs f > 0) and a fractional Zener model (k0 = 1, kinf = 6, tau = 1 ms,
a = 0.45) sampled at 40 points over 0.1-1000 Hz. At equal order: max relative
error at the data, fit time (median of repeats), stability, and passivity of the
stiffness (Im K >= 0 on 1e-4 ... 1e7 Hz, and Re K(0) > 0).

* ssstack vf: vector fitting (relaxed), passivity checked exactly and enforced.
* ssstack maxwell: generalized Maxwell (real springs and dashpots).
* scikit-rf: ``VectorFitting`` of a 1-port whose "S-parameter" is K (only the fit is
  used; its S-parameter passivity is a different notion); half the poles real, half
  complex pairs at even orders.
* AAA: ``scipy.interpolate.AAA`` on s = 2 pi i f, ``max_terms = order + 1`` (a
  rational function of type (order, order)) — with complex coefficients: its poles
  are not in conjugate pairs, so it is not the stiffness of a real spring.

Run: ``python benchmarks/bench_vectfit.py`` (needs scikit-rf: ``pip install scikit-rf``).
"""

from __future__ import annotations

import warnings

import numpy as np

from _common import median_time
from elastomers.fitting import fit_stiffness
from elastomers.fractional import FractionalZener
from elastomers.rational import RationalStiffness
from elastomers.viton import viton_table1

GRID = np.logspace(-4, 7, 20001)


def judge(fun, poles, f, K):
    err = float(np.max(np.abs(fun(f) - K) / np.abs(K)))
    stable = bool(np.all(np.real(poles) < 0))
    Kg = fun(GRID)
    passive = bool(np.all(np.imag(Kg) >= -1e-12 * np.abs(Kg)) and np.real(fun(np.array([1e-9]))[0]) > 0)
    p = np.asarray(poles, complex)
    real = bool(np.allclose(np.sort_complex(p), np.sort_complex(np.conj(p)), rtol=1e-6, atol=0))
    return err, stable, passive and real, real


def ours(f, K, n, method):
    res, t = median_time(lambda: fit_stiffness(f, K, order=n, method=method))
    m = res.model
    return (*judge(m.at, m.poles, f, K), t)


def skrf_fit(f, K, n):
    import skrf
    from skrf.vectorFitting import VectorFitting

    nw = skrf.Network(frequency=skrf.Frequency.from_f(f, unit="hz"), s=K.reshape(-1, 1, 1))
    n_c = n // 2 // 2 * 1 if n >= 4 else 0
    n_r = n - 2 * n_c

    def run():
        vf = VectorFitting(nw)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            vf.vector_fit(n_poles_real=n_r, n_poles_cmplx=n_c, init_pole_spacing="log")
        return vf

    vf, t = median_time(run)
    p = vf.poles
    r = vf.residues[0]
    poles = np.concatenate([p, np.conj(p[p.imag != 0])])
    res = np.concatenate([r, np.conj(r[p.imag != 0])])
    m = RationalStiffness(float(np.real(vf.constant_coeff[0])), float(np.real(vf.proportional_coeff[0])),
                          tuple(poles), tuple(res))
    return (*judge(m.at, m.poles, f, K), t)


def aaa_fit(f, K, n):
    from scipy.interpolate import AAA

    s = 2j * np.pi * f

    def run():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return AAA(s, K, max_terms=n + 1, rtol=0)

    r, t = median_time(run)
    fun = lambda ff: r(2j * np.pi * np.asarray(ff, float))  # noqa: E731
    return (*judge(fun, r.poles(), f, K), t)


def main():
    fv, k1, k2 = viton_table1()
    fv = np.array(fv)
    Kv = np.array(k1) + 1j * np.array(k2)
    sel = fv > 0
    zener = FractionalZener(1.0, 6.0, 1e-3, 0.45)
    fz = np.logspace(-1, 3, 40)
    cases = [("VITON Table 1", fv[sel], Kv[sel]), ("fractional Zener", fz, zener.at(fz))]
    print("rational fits at equal order: max rel error | time (ms) | stable | passive")
    for name, f, K in cases:
        print(f"\n{name} ({len(f)} points)")
        print(f"{'order':>5}  {'ssstack vf':>28}  {'ssstack maxwell':>28}  {'scikit-rf':>28}  {'AAA':>28}")
        for n in (2, 4, 6, 8):
            cells = []
            for fn in (lambda: ours(f, K, n, "vf"), lambda: ours(f, K, n, "maxwell"),
                       lambda: skrf_fit(f, K, n), lambda: aaa_fit(f, K, n)):
                try:
                    e, st, pa, re, t = fn()
                    cells.append(f"{e:8.4f} {t * 1e3:6.1f}ms {'S' if st else 'u'}{'P' if pa else 'n'}"
                                 f"{'R' if re else 'c'}")
                except Exception as exc:   # a peer that fails is reported, not hidden
                    cells.append(f"{'failed: ' + type(exc).__name__:>28}")
            print(f"{n:5d}  " + "  ".join(f"{c:>28}" for c in cells))
    print("\nS/u: stable/unstable poles; P/n: passive/not passive stiffness on 1e-4..1e7 Hz;"
          " R/c: real-valued model (conjugate pairs) / complex coefficients (no real spring has them;"
          " AAA fits those, which is why its errors are small)")


if __name__ == "__main__":
    main()
