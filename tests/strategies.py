"""Hypothesis strategies: random, fully restrained stacks."""

import numpy as np
from hypothesis import strategies as st

from elastomers.models import Constant, FourPole, FrequencyTable
from ssstack import Axis, Body, GroundMotion, PointLoad, Sensor, Spring, Stack


@st.composite
def stiffness(draw, scale):
    kind = draw(st.sampled_from(["real", "complex", "four-pole", "table"]))
    k = scale * draw(st.floats(0.3, 3.0))
    if kind == "real":
        return Constant(k)
    if kind == "complex":
        return Constant(complex(k, k * draw(st.floats(0.0, 0.5))))
    if kind == "four-pole":
        return FourPole(k, k * draw(st.floats(0.1, 3.0)), k / (2 * np.pi * draw(st.floats(1.0, 300.0))))
    f = (0.0, 5.0, 50.0, 500.0)
    return FrequencyTable(f, tuple(k * (1 + 0.3 * i) for i in range(4)), tuple(k * 0.1 * i for i in range(4)))


@st.composite
def stacks(draw, max_bodies=4):
    """A tree of 1..max_bodies bodies, each held by >= 3 non-collinear springs."""
    nb = draw(st.integers(1, max_bodies))
    bodies = []
    springs = []
    for i in range(nb):
        m = draw(st.floats(0.5, 50.0))
        cm = (draw(st.floats(-0.1, 0.1)), draw(st.floats(-0.1, 0.1)), 0.2 * i + 0.1)
        a, b, c = (draw(st.floats(0.05, 0.5)) for _ in range(3))
        J = np.diag([m * (b * b + c * c), m * (a * a + c * c), m * (a * a + b * b)]) / 12
        tilt = draw(st.floats(-0.3, 0.3)) * J[0, 0]
        J[0, 1] = J[1, 0] = tilt * 0.5
        bodies.append(Body(f"b{i}", m, cm, tuple(map(tuple, J))))
        parent = "ground" if i == 0 else f"b{draw(st.integers(0, i - 1))}"
        for j, ang in enumerate((0.3, 2.4, 4.4)):
            p = (cm[0] + 0.2 * np.cos(ang), cm[1] + 0.2 * np.sin(ang), cm[2] - 0.1)
            axes = tuple(Axis(draw(stiffness(1e4)), draw(st.sampled_from([0.0, 5.0])),
                              draw(st.sampled_from([0.0, 0.05]))) for _ in range(3))
            springs.append(Spring(f"s{i}_{j}", parent, f"b{i}", p, p, axes))
    exc = tuple(GroundMotion(f"{d}_g", d) for d in ("x", "y", "z", "rx", "ry", "rz"))
    exc += (PointLoad("f0", "b0", bodies[0].cm, (1, 0.5, 0.2)),
            PointLoad("f1", bodies[-1].name, (0.05, 0.0, bodies[-1].cm[2]), (0, 0, 1)))
    sens = (Sensor("u0", "b0", "point", bodies[0].cm, (1, 0.5, 0.2)),
            Sensor("u1", bodies[-1].name, "point", (0.05, 0.0, bodies[-1].cm[2]), (0, 0, 1)),
            Sensor.dof("top_rz", bodies[-1], "rz"))
    return Stack("random", tuple(bodies), tuple(springs), exc, sens)
