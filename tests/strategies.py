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


# --------------------------------------------------------------------------------------
# The differential harness (tests/test_differential.py): scaled random stacks whose
# springs draw from every stiffness model of the package.
# --------------------------------------------------------------------------------------

from elastomers.fractional import FractionalZener  # noqa: E402
from elastomers.rational import RationalStiffness  # noqa: E402
from elastomers.viton import viton_table1  # noqa: E402

#: Every spring model the harness draws. "exact" ones have a finite-dimensional
#: realization (realize() uses them as they are); "fitted" ones are replaced by passive
#: rational fits first (ssstack.statespace.fitted), so they agree with the direct solve only to the
#: fit's accuracy.
EXACT_KINDS = ("constant", "viscous", "four-pole", "rational")
FITTED_KINDS = ("complex", "loss", "table", "fractional")
ALL_KINDS = EXACT_KINDS + FITTED_KINDS

#: A drawn spring model: the Axis and what it is (kind, damping ratio or loss it adds).
_log_uniform = lambda lo, hi: st.floats(np.log10(lo), np.log10(hi)).map(lambda x: float(10.0 ** x))  # noqa: E731


@st.composite
def axis_model(draw, k, f_hz, kinds=ALL_KINDS, light=False, loss=True, min_damping=1e-3):
    """One spring axis of stiffness scale ``k`` (N/m) whose dynamics sit near ``f_hz``.

    Returns ``(Axis, kind, damping)`` where ``damping`` is the damping ratio (viscous) or
    loss factor the axis adds at ``f_hz`` (for the modes check). ``light``: only constant
    springs with small viscous damping or (``loss``) a small loss factor.
    """
    w = 2 * np.pi * f_hz
    if light:
        kind = draw(st.sampled_from(("viscous", "loss") if loss else ("viscous",)))
        zeta = draw(_log_uniform(min_damping, 0.03))
        if kind == "viscous":
            return Axis(Constant(k), 2 * zeta * k / w), kind, zeta
        return Axis(Constant(k), 0.0, 2 * zeta), kind, 2 * zeta
    kind = draw(st.sampled_from(kinds))
    if kind == "constant":
        # always a little viscous damping: at an undamped resonance no two formulations
        # agree beyond eps * condition number
        zeta = draw(_log_uniform(1e-3, 0.05))
        return Axis(Constant(k), 2 * zeta * k / w), kind, zeta
    if kind == "viscous":
        zeta = draw(_log_uniform(0.05, 1.0))
        return Axis(Constant(k), 2 * zeta * k / w), kind, zeta
    if kind == "complex":
        eta = draw(_log_uniform(0.01, 0.3))
        return Axis(Constant(complex(k, k * eta))), kind, eta
    if kind == "loss":
        eta = draw(_log_uniform(0.01, 0.3))
        return Axis(Constant(k), 0.0, eta), kind, eta
    if kind == "table":
        # the VITON Table 1 shape, its stiffness scaled to k and its frequencies moved so
        # that its stiffening sits around f_hz
        fs = f_hz / 10.0 ** draw(st.floats(0.0, 2.0))
        f, k1, k2 = viton_table1()
        tab = FrequencyTable(tuple(x * fs for x in f), tuple(k * a for a in k1), tuple(k * b for b in k2))
        return Axis(tab), kind, 0.1
    corner = f_hz * 10.0 ** draw(st.floats(-1.0, 1.0))
    if kind == "four-pole":
        k2 = k * draw(_log_uniform(0.1, 3.0))
        return Axis(FourPole(k, k2, k2 / (2 * np.pi * corner))), kind, 0.1
    if kind == "fractional":
        kinf = k * draw(st.floats(1.5, 5.0))
        return Axis(FractionalZener(k, kinf, 1 / (2 * np.pi * corner), draw(st.floats(0.2, 1.0)))), kind, 0.1
    # rational: a generalized Maxwell model in pole-residue form (1-3 branches, DC = k)
    # and sometimes a small viscous term e
    nbr = draw(st.integers(1, 3))
    poles, residues, d = [], [], k
    for i in range(nbr):
        p = 2 * np.pi * corner * 10.0 ** draw(st.floats(-0.5, 0.5)) * (1 + 0.3 * i)
        ki = k * draw(_log_uniform(0.1, 2.0))
        poles.append(-p)
        residues.append(-ki * p)
        d += ki
    e = draw(st.sampled_from([0.0, 0.01 * k / w]))
    return Axis(RationalStiffness(d, e, tuple(poles), tuple(residues))), kind, 0.1


@st.composite
def scaled_stacks(draw, max_bodies=6, kinds=ALL_KINDS, light=False, min_bodies=1, max_fitted=2,
                  min_damping=1e-3):
    """Random stacks of ``min_bodies..max_bodies`` rigid bodies, well posed at any scale.

    The stack draws a mass scale (1e-2..1e4 kg), a size scale (0.05..2 m) and a target
    frequency (0.1..300 Hz); bodies vary within a decade (masses) and a factor 3 (sizes)
    of them. Body ``i`` stands on one or several lower bodies (or the ground): chains and
    branched stacks (several bodies on one, a body on several). Every connection is 3
    pads at random points (distinct angles on a circle, never collinear) whose stiffness
    holds the weight above at a frequency within a factor 2 of the target, so every
    mode lies in ~0.03..1000 Hz whatever the scale. A connection's pads share one model
    per axis (lateral, axial), drawn from ``kinds``; at most ``max_fitted`` fitted models
    (table, complex, loss factor, fractional: each costs a rational fit) a stack, the
    other springs exact. ``light``: constant springs with light viscous damping or (within
    the fitted budget) a light loss factor, for the modes check; ``min_damping``: their
    smallest damping ratio (loss factor / 2).

    Excitations: the six ground motions and two point loads on random bodies at random
    points; sensors: displacements collocated with the loads (for reciprocity), the top
    body's z and rz, a velocity, and an acceleration of a body with no ground springs.
    The stack carries its draw as ``stack.name`` (for messages) and the attribute-free
    metadata in ``info`` (returned alongside): ``(stack, info)``.
    """
    nb = draw(st.integers(min_bodies, max_bodies))
    m0 = draw(_log_uniform(1e-2, 1e4))
    L0 = draw(_log_uniform(0.05, 2.0))
    f0 = draw(_log_uniform(0.1, 300.0))
    bodies, parents = [], []
    for i in range(nb):
        m = m0 * 10.0 ** draw(st.floats(-0.5, 0.5))
        a, b, c = (L0 * draw(st.floats(0.4, 1.2)) for _ in range(3))
        cm = (L0 * draw(st.floats(-0.3, 0.3)), L0 * draw(st.floats(-0.3, 0.3)), L0 * 1.5 * (i + 0.5))
        J = np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) * m / 12
        t = draw(st.floats(-0.2, 0.2)) * min(J[0, 0], J[1, 1])
        J[0, 1] = J[1, 0] = t
        bodies.append(Body(f"b{i}", m, cm, tuple(map(tuple, J))))
        below = ["ground"] + [f"b{j}" for j in range(i)]
        if i == 0:
            parents.append(("ground",))
        else:
            first = draw(st.sampled_from(below))
            more = draw(st.lists(st.sampled_from(below), max_size=2, unique=True))
            parents.append(tuple(dict.fromkeys([first] + more)))
    # the weight each body carries: its own and that of the bodies on it, shared among
    # its supports
    carried = [b.mass for b in bodies]
    for i in reversed(range(nb)):
        for p in parents[i]:
            if p != "ground":
                carried[int(p[1:])] += carried[i] / len(parents[i])
    n_fitted = 0
    springs, info = [], {"kinds": set(), "damping": [], "f0": f0, "m0": m0, "L0": L0,
                         "parents": parents}
    for i, body in enumerate(bodies):
        for p in parents[i]:
            fc = min(max(f0 * 10.0 ** draw(st.floats(-0.3, 0.3)), 0.1), 300.0)
            kz = carried[i] / len(parents[i]) * (2 * np.pi * fc) ** 2 / 3
            kx = kz * draw(st.floats(0.2, 1.0))
            axes, dampings = [], []
            for kk in (kx, kz):
                # a fitted model costs a rational fit (seconds): at most max_fitted a stack
                budget = n_fitted < max_fitted
                usable = kinds if budget else tuple(k for k in kinds if k in EXACT_KINDS) or EXACT_KINDS
                ax, kind, d = draw(axis_model(kk, fc, usable, light, budget, min_damping))
                n_fitted += kind in FITTED_KINDS
                axes.append(ax)
                info["kinds"].add(kind)
                dampings.append(d)
            axes.insert(0, axes[0])          # x and y lateral: one model
            info["damping"] += dampings
            r = 0.5 * L0 * draw(st.floats(0.3, 1.0))
            z = body.cm[2] - 0.75 * L0
            for j, ang in enumerate((0.0, 2.1, 4.2)):
                ang += draw(st.floats(-0.5, 0.5))
                pt = (body.cm[0] + r * np.cos(ang), body.cm[1] + r * np.sin(ang), z)
                springs.append(Spring(f"{p}-{body.name}.{j}", p, body.name, pt, pt, tuple(axes)))
    exc = tuple(GroundMotion(f"{d}_g", d) for d in ("x", "y", "z", "rx", "ry", "rz"))
    loads, sens = [], []
    for k in range(2):
        body = bodies[draw(st.integers(0, nb - 1))]
        pt = tuple(c + L0 * draw(st.floats(-0.4, 0.4)) for c in body.cm)
        dr = (draw(st.floats(-1, 1)), draw(st.floats(-1, 1)), draw(st.sampled_from([-1.0, 1.0])))
        loads.append(PointLoad(f"f{k}", body.name, pt, dr))
        sens.append(Sensor(f"u{k}", body.name, "point", pt, dr))
    top = bodies[-1]
    sens += [Sensor.dof("top_z", top, "z"), Sensor.dof("top_x", top, "x"), Sensor.dof("top_rz", top, "rz"),
             Sensor("v_top", top.name, "point", top.cm, (0.3, 0.0, 1.0), "velocity")]
    free = [b for i, b in enumerate(bodies) if "ground" not in parents[i]]
    if free:
        sens.append(Sensor.dof("a_free", free[-1], "z", "acceleration"))
    stack = Stack("random", tuple(bodies), tuple(springs), exc + tuple(loads), tuple(sens))
    return stack, info
