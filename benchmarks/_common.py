"""Shared by the benchmark scripts: timing, and the chain stacks they measure.

Scripts load it by file path: ``benchmarks/reduction.py`` is named like the
``reduction`` package, so this folder is never put on ``sys.path``.
"""

from __future__ import annotations

import time

import numpy as np

from elastomers.models import FourPole
from ssstack import Axis, Body, GroundMotion, Sensor, Spring, Stack
from ssstack.model.shapes import Horseshoe

SHEAR = FourPole(2.05e4 / 4, 5.79e4 / 4, 18.8 / 4)
COMP = FourPole(2.17e5 / 4, 2.52e5 / 4, 75.0 / 4)


def median_time(fn, repeats: int = 5):
    """``(result, median seconds)`` of ``repeats`` calls of ``fn``."""
    ts, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return out, float(np.median(ts))


def chain(n: int) -> Stack:
    """N lead horseshoes on four-pole pads (4 per stage, like 40m-cubes): 24 N states."""
    bodies, springs, lower = [], [], "ground"
    for i in range(n):
        z = 0.0445 * i
        b = Body.from_shape(f"h{i}", Horseshoe(0.2794, 0.0381, 0.01905, "+x", (0.0, 0.0, z + 0.0349)),
                            density=11340.0)
        bodies.append(b)
        for k, (x, y) in enumerate([(0.12, 0.12), (-0.12, 0.12), (-0.12, -0.12), (0.12, -0.12)]):
            p = (x, y, z + 0.0127)
            springs.append(Spring(f"p{i}_{k}", lower, b.name, p, p, (Axis(SHEAR), Axis(SHEAR), Axis(COMP))))
        lower = b.name
    top = bodies[-1]
    return Stack(f"chain{n}", tuple(bodies), tuple(springs),
                 (GroundMotion("x_g", "x"), GroundMotion("z_g", "z")),
                 (Sensor.dof("x_top", top, "x"), Sensor.dof("z_top", top, "z")))


