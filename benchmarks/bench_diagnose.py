"""Diagnosis: time per data set (9 TFs x 1000 frequencies of 40m-cubes) and detection rate
over a seeded batch of hidden-effect cases, in one run.

Each case hides one effect of the catalogue (drawn as in tests/test_diagnose.py, by
:mod:`ssstack.diagnosis.synthetic`, independent of the diagnosis's own extension code), noise 1-3%.
A case is *detected* when the only finding is the hidden cause with its key parameter
within tolerance (frequencies 2%, factors and levels 10%, offsets 15%).

Run: ``python benchmarks/bench_diagnose.py [cases per cause, default 3]``
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ssstack import example
from ssstack.diagnosis import synthetic as syn
from ssstack.diagnosis.diagnose import diagnose

TFS = ["x_cm/x_g", "x_cm/z_g", "z_cm/z_g", "z_cm/x_g", "y_cm/x_g", "y_cm/z_g", "x_edge/z_g", "z_edge/z_g",
       "x_edge/x_g"]
F = np.geomspace(1, 1000, 1000)


def sign(rng):
    return 1.0 if rng.random() < 0.5 else -1.0


def case(cause, rng, st):
    """(data, check) for one hidden effect."""
    noise = rng.uniform(0.01, 0.03)
    if cause == "internal_resonance":
        body = ["horseshoe1", "horseshoe2", "top"][int(rng.integers(3))]
        f0 = rng.uniform(60, 400)
        truth = syn.rattler(st, body, f0, rng.uniform(0.005, 0.02), rng.uniform(0.04, 0.08) * st.body(body).mass, "z")
        return syn.measure(truth, TFS, F, noise=noise, rng=rng), lambda p: abs(p["frequency_hz"] / f0 - 1) < 0.02
    if cause == "noise_floor":
        L = 10 ** rng.uniform(-4.3, -3.3)
        return (syn.measure(st, TFS, F, noise=noise, rng=rng, acoustic=(L, None)),
                lambda p: abs(p["level"] / L - 1) < 0.1)
    if cause in ("stiffness_scale", "damping_scale"):
        k = rng.uniform(0.6, 0.85) if rng.random() < 0.5 else rng.uniform(1.2, 1.7)
        truth = syn.scaled_elastomers(st, k) if cause == "stiffness_scale" else syn.scaled_elastomers(st, 1.0, k)
        return syn.measure(truth, TFS, F, noise=noise, rng=rng), lambda p: abs(p["factor"] / k - 1) < 0.1
    if cause == "spring_nonuniformity":
        pad = st.springs[int(rng.integers(len(st.springs)))].name
        k = rng.uniform(1.3, 1.8) if rng.random() < 0.5 else rng.uniform(0.5, 0.75)
        return (syn.measure(syn.scaled_elastomers(st, k, springs={pad}), TFS, F, noise=noise, rng=rng),
                lambda p: p["spring"] == pad and abs(p["factor"] / k - 1) < 0.1)
    if cause == "cm_offset":
        body = ["horseshoe1", "horseshoe2", "top"][int(rng.integers(3))]
        off = np.array([sign(rng) * rng.uniform(0.005, 0.015), 0, 0])
        return (syn.measure(syn.moved_cm(st, body, off), TFS, F, noise=noise, rng=rng),
                lambda p: p["body"] == body and np.linalg.norm(np.subtract(p["offset_m"], off)) < 0.15 * np.linalg.norm(off))
    if cause == "sensor_offset":
        s, ax = [("x_cm", 2), ("z_cm", 0), ("x_edge", 2), ("z_edge", 0)][int(rng.integers(4))]
        off = np.zeros(3)
        off[ax] = sign(rng) * rng.uniform(0.01, 0.03)
        return (syn.measure(syn.moved_sensor(st, s, off), TFS, F, noise=noise, rng=rng),
                lambda p: p["sensor"] == s and np.linalg.norm(np.subtract(p["offset_m"], off)) < 0.15 * np.linalg.norm(off))
    if cause == "support_resonance":
        f0 = rng.uniform(20, 80)
        return (syn.measure(syn.support(st, f0, rng.uniform(0.02, 0.08)), TFS, F, noise=noise, rng=rng),
                lambda p: abs(p["frequency_hz"] / f0 - 1) < 0.02)
    if cause == "drive_cross_coupling":
        e, into = [("z_g", "x_g"), ("x_g", "z_g")][int(rng.integers(2))]
        k = sign(rng) * rng.uniform(0.02, 0.1)
        return (syn.measure(st, TFS, F, noise=noise, rng=rng, cross=[(e, into, k)]),
                lambda p: (p["excitation"], p["into"]) == (e, into) and abs(p["factor"] / k - 1) < 0.1)
    if cause == "base_rocking":
        a = sign(rng) * rng.uniform(0.2, 1.0)
        return (syn.measure(st, TFS, F, noise=noise, rng=rng, cross=[("x_g", "ry_g", a)]),
                lambda p: abs(p["factor"] / a - 1) < 0.1)
    raise ValueError(cause)


CAUSES = ("internal_resonance", "noise_floor", "stiffness_scale", "damping_scale", "spring_nonuniformity",
          "cm_offset", "sensor_offset", "support_resonance", "drive_cross_coupling", "base_rocking")


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    st = example("40m-cubes")
    print(f"40m-cubes, {len(TFS)} TFs x {len(F)} frequencies, {n} seeded cases per cause")
    print(f"{'cause':22s} {'detected':>8s} {'median time (s)':>16s} {'max time (s)':>12s}")
    total, hits, times = 0, 0, []
    for ci, cause in enumerate(CAUSES):
        ok, ts = 0, []
        for k in range(n):
            rng = np.random.default_rng(1000 * ci + k)
            data, check = case(cause, rng, st)
            t = time.perf_counter()
            d = diagnose(st, data)
            ts.append(time.perf_counter() - t)
            if [f.cause for f in d.findings] == [cause] and check(d.findings[0].parameters):
                ok += 1
        total += n
        hits += ok
        times += ts
        print(f"{cause:22s} {ok:>4d}/{n:<3d} {np.median(ts):16.2f} {max(ts):12.2f}")
    clean = 0
    for k in range(n):
        d = diagnose(st, syn.measure(st, TFS, F, noise=0.03, rng=k))
        clean += d.findings == ()
    print(f"{'(clean data)':22s} {clean:>4d}/{n:<3d} (no finding)")
    print(f"detection rate {hits}/{total}; time per data set: median {np.median(times):.2f} s, max {max(times):.2f} s")


if __name__ == "__main__":
    main()
