"""Hypothesis strategies: random, fully restrained stacks."""

import numpy as np
from hypothesis import strategies as st

from elastomers.models import Constant, FourPole, FrequencyTable
from ssstack import Axis, Body, GroundMotion, Node, PointLoad, Sensor, Spring, Stack


@st.composite
def stiffness(draw, scale, realizable=False):
    kinds = ["real", "four-pole"] if realizable else ["real", "complex", "four-pole", "table"]
    kind = draw(st.sampled_from(kinds))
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
def stacks(draw, max_bodies=4, realizable=False, nodes=False):
    """A tree of 1..max_bodies bodies, each held by >= 3 non-collinear springs.

    ``realizable``: only constant, viscous and four-pole springs (no tables,
    complex constants or loss factors). ``nodes``: one spring of the first body
    is two springs in series through a massless node.
    """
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
            # realizable stacks are always damped: at an undamped resonance no two
            # formulations agree beyond eps * condition number
            damping = st.floats(0.5, 5.0) if realizable else st.sampled_from([0.0, 5.0])
            axes = tuple(Axis(draw(stiffness(1e4, realizable)), draw(damping),
                              0.0 if realizable else draw(st.sampled_from([0.0, 0.05]))) for _ in range(3))
            springs.append(Spring(f"s{i}_{j}", parent, f"b{i}", p, p, axes))
    node_list = ()
    if nodes:
        # replace the first spring by two in series through a massless node
        first = springs[0]
        pn = (first.point_a[0], first.point_a[1], first.point_a[2] - 0.05)
        damp = draw(st.sampled_from([0.0, 3.0]))
        lower = tuple(Axis(draw(stiffness(2e4, True)), damp if first.body_a != "ground" else 0.0) for _ in range(3))
        upper = tuple(Axis(draw(stiffness(2e4, True)), draw(st.sampled_from([0.0, 2.0]))) for _ in range(3))
        springs[0] = Spring("low", first.body_a, "n0", pn, pn, lower)
        springs.insert(1, Spring("up", "n0", first.body_b, first.point_b, first.point_b, upper))
        node_list = (Node("n0", pn),)
    exc = tuple(GroundMotion(f"{d}_g", d) for d in ("x", "y", "z", "rx", "ry", "rz"))
    exc += (PointLoad("f0", "b0", bodies[0].cm, (1, 0.5, 0.2)),
            PointLoad("f1", bodies[-1].name, (0.05, 0.0, bodies[-1].cm[2]), (0, 0, 1)))
    sens = (Sensor("u0", "b0", "point", bodies[0].cm, (1, 0.5, 0.2)),
            Sensor("u1", bodies[-1].name, "point", (0.05, 0.0, bodies[-1].cm[2]), (0, 0, 1)),
            Sensor.dof("top_rz", bodies[-1], "rz"),
            Sensor("v1", bodies[-1].name, "point", bodies[-1].cm, (0.3, 0, 1), "velocity"))
    return Stack("random", tuple(bodies), tuple(springs), exc, sens, nodes=node_list)
