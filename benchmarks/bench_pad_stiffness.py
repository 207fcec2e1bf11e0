"""Pad stiffness by finite elements: the tables of docs/pad-stiffness.md, in one run.

1. Mesh convergence of the fine (mixed u-p) models: axisymmetric axial and shear of the
   assumed seed cone, and the 3D quarter model against the axisymmetric one.
2. The coarse model (two 20-node bricks, pure displacement) against the fine one, over nu,
   split into locking (coarse vs fine on the same pyramid) and geometry (fine pyramid vs
   fine cone), for the plausible pyramids: equal end areas, and circumscribing the cone.
3. The seed's calibration: E from K_ax = 1709.1 lbf/in, then K_sh, for several cones 2 in long.
4. Shape-factor results for thin bonded discs.

Run: ``python benchmarks/bench_pad_stiffness.py`` (a few minutes; the 3D models dominate).
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import brentq

from elastomers.pad_fe import (PadGeometry, axisymmetric_per_modulus, coarse_brick_axial,
                               shape_factor_compression_modulus, solid3d_per_modulus)

IN = 0.0254
LBF_IN = 4.4482216152605 / 0.0254
K_AX = 1709.1 * LBF_IN          # seed, section 2
E_SEED = 13.59e6
NU = 0.499
CONE = PadGeometry("cone", height=2 * IN, d_bottom=1.68 * IN, d_top=1.176 * IN)


def convergence():
    print("## 1. Mesh convergence (assumed cone 1.68 -> 1.176 in, 2 in long, nu = 0.499), per unit E (m)")
    print(f"{'n':>4} {'axial':>12} {'shear':>12} {'axial err':>10} {'shear err':>10} {'time (s)':>8}")
    ref_a, ref_s = axisymmetric_per_modulus(CONE, NU, 0, 128), axisymmetric_per_modulus(CONE, NU, 1, 128)
    for n in (4, 8, 16, 32, 64):
        t = time.perf_counter()
        a, s = axisymmetric_per_modulus(CONE, NU, 0, n), axisymmetric_per_modulus(CONE, NU, 1, n)
        print(f"{n:4d} {a:12.7g} {s:12.7g} {a / ref_a - 1:10.2e} {s / ref_s - 1:10.2e} {time.perf_counter() - t:8.2f}")
    print(f"{128:4d} {ref_a:12.7g} {ref_s:12.7g} {'(reference)':>21}")
    print("3D quarter model (tetrahedra, P2/P1) against the axisymmetric reference:")
    for n in (3, 4, 6, 8):
        t = time.perf_counter()
        a, s = solid3d_per_modulus(CONE, NU, "axial", n), solid3d_per_modulus(CONE, NU, "shear", n)
        print(f"{n:4d} {a:12.7g} {s:12.7g} {a / ref_a - 1:10.2e} {s / ref_s - 1:10.2e} {time.perf_counter() - t:8.2f}")
    return ref_a, ref_s


def coarse(ref_nu_cache={}):
    print("\n## 2. Coarse 2-brick model (20-node, pure displacement) against the fine cone")
    print(f"{'nu':>7} {'pyramid':>14} {'coarse/fine':>11} {'locking':>8} {'geometry':>8} {'8 bricks':>8}")
    for nu in (0.3, 0.45, 0.49, 0.499, 0.4999):
        fine_cone = axisymmetric_per_modulus(CONE, nu, 0, 64)
        for name, f in (("equal areas", np.sqrt(np.pi) / 2), ("circumscribed", 1.0)):
            pyr = PadGeometry("pyramid", height=CONE.height, d_bottom=CONE.d_bottom * f, d_top=CONE.d_top * f)
            kc = coarse_brick_axial(pyr.d_bottom, pyr.d_top, pyr.height, 1.0, nu)
            k8 = coarse_brick_axial(pyr.d_bottom, pyr.d_top, pyr.height, 1.0, nu, elements=8)
            fine_pyr = solid3d_per_modulus(pyr, nu, "axial", 4)
            print(f"{nu:7.4f} {name:>14} {kc / fine_cone:11.3f} {kc / fine_pyr:8.3f} {fine_pyr / fine_cone:8.3f} "
                  f"{k8 / fine_cone:8.3f}")
    print("(locking = coarse / fine on the same pyramid; geometry = fine pyramid / fine cone;"
          " 8 bricks: the same pure-displacement elements, 8 through the height)")
    print("Squat pads lock more. Coarse/fine at nu = 0.499 for a cylinder of equal-area square section:")
    for hd in (1.4, 1.0, 0.5, 0.25):
        d = 1.4 * IN
        g = PadGeometry("cylinder", height=hd * d, d_bottom=d)
        fine = axisymmetric_per_modulus(g, NU, 0, 48)
        s = d * np.sqrt(np.pi) / 2
        print(f"   h/d = {hd:4.2f} (S = {g.shape_factor():.2f}): "
              f"{coarse_brick_axial(s, s, g.height, 1.0, NU) / fine:.3f}")


def calibration():
    print("\n## 3. Calibration: E from K_ax = 1709.1 lbf/in (nu = 0.499, cones 2 in long, n = 32)")
    print(f"{'d_bottom (in)':>13} {'d_top (in)':>10} {'E (MPa)':>8} {'K_sh (lbf/in)':>13} {'K_sh/K_ax':>9}")
    for db, dt in ((1.4, 1.4), (1.5, 1.25), (1.68, 1.176), (1.75, 1.25), (2.0, 1.0), (1.25, 1.25), (1.5, 1.5)):
        g = PadGeometry("cone", height=2 * IN, d_bottom=db * IN, d_top=dt * IN)
        a, s = axisymmetric_per_modulus(g, NU, 0, 32), axisymmetric_per_modulus(g, NU, 1, 32)
        E = K_AX / a
        print(f"{db:13.3f} {dt:10.3f} {E / 1e6:8.3f} {E * s / LBF_IN:13.1f} {s / a:9.4f}")
    print("cones that give the seed's E = 13.59 MPa exactly (n = 32), by taper d_top/d_bottom:")
    for taper in (1.0, 0.8, 0.7, 0.6, 0.5):
        f = lambda db: axisymmetric_per_modulus(  # noqa: E731
            PadGeometry("cone", height=2 * IN, d_bottom=db * IN, d_top=taper * db * IN), NU, 0, 32) - K_AX / E_SEED
        db = brentq(f, 0.5, 3.0, xtol=1e-6)
        g = PadGeometry("cone", height=2 * IN, d_bottom=db * IN, d_top=taper * db * IN)
        a, s = axisymmetric_per_modulus(g, NU, 0, 32), axisymmetric_per_modulus(g, NU, 1, 32)
        print(f"   taper {taper:.2f}: {db:.4f} -> {taper * db:.4f} in; K_sh {E_SEED * s / LBF_IN:6.1f} lbf/in, "
              f"K_sh/K_ax {s / a:.4f} (seed 284.9, {284.9 / 1709.1:.4f})")


def shape_factor():
    print("\n## 4. Thin bonded discs against E_c = E (1 + 2 S^2) [1/E_c' = 1/E_c + 1/K_bulk]")
    print(f"{'S':>5} {'nu':>7} {'FE E_c/E':>9} {'formula':>9} {'ratio':>7}")
    d = 0.1
    for S in (0.25, 0.5, 1.0, 2.0, 5.0):
        for nu in (0.5, 0.499, 0.49):
            g = PadGeometry("cylinder", height=d / (4 * S), d_bottom=d)
            Ec = axisymmetric_per_modulus(g, nu, 0, 32) * g.height / g.loaded_area()
            th = shape_factor_compression_modulus(1.0, nu, S)
            print(f"{S:5.2f} {nu:7.4f} {Ec:9.4g} {th:9.4g} {Ec / th:7.3f}")


if __name__ == "__main__":
    convergence()
    coarse()
    calibration()
    shape_factor()
