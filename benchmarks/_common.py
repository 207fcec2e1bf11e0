"""Shared by the benchmark scripts: timing, and the chain stacks they measure.

The scripts are named ``bench_*.py``, so none shadows a package when ``python
benchmarks/bench_x.py`` puts this folder on ``sys.path``; they import this module by name.
"""

from __future__ import annotations

import time

import numpy as np

from elastomers.models import Constant, FourPole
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




def box_chain(n: int) -> Stack:
    """N 5 kg boxes (0.4 x 0.3 x 0.1 m) 0.2 m apart, each on four elastic + viscous springs:
    constant matrices, so the first-order form of the stack is exact; 6 N DOFs."""
    m, (a, b, c) = 5.0, (0.4, 0.3, 0.1)
    J = m / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    axes = (Axis(Constant(2e3), 3.0), Axis(Constant(2e3), 3.0), Axis(Constant(1e4), 5.0))
    bodies, springs, lower = [], [], "ground"
    for i in range(n):
        body = Body(f"b{i}", m, (0.0, 0.0, 0.2 * i + 0.1), tuple(map(tuple, J)))
        bodies.append(body)
        for k, (x, y) in enumerate([(0.2, 0.15), (-0.2, 0.15), (-0.2, -0.15), (0.2, -0.15)], 1):
            p = (x, y, 0.2 * i)
            springs.append(Spring(f"s{i}_{k}", lower, body.name, p, p, axes))
        lower = body.name
    return Stack(f"chain{n}", tuple(bodies), tuple(springs), (GroundMotion("z_g", "z"),),
                 (Sensor.dof("z_top", bodies[-1], "z"),))
