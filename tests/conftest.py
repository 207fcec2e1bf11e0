"""Shared helpers: small stacks built in Python with known closed-form answers."""

import os

import numpy as np
from hypothesis import settings

# CI runs the property tests on a fixed set of examples (reproducible landings);
# locally they draw new examples every run.
settings.register_profile("ci", derandomize=True, print_blob=True)
if os.environ.get("CI"):
    settings.load_profile("ci")

from elastomers.models import Constant
from ssstack import Axis, Body, GroundMotion, PointLoad, Sensor, Spring, Stack


def box_body(name, mass, cm, size=(0.4, 0.3, 0.1)):
    a, b, c = size
    J = mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])
    return Body(name, mass, cm, tuple(map(tuple, J)))


def four_springs(name, lower, upper, z, kx, ky, kz, a=0.2, b=0.15, cx=0.0, cz=0.0, eta=0.0):
    out = []
    for k, (x, y) in enumerate([(a, b), (-a, b), (-a, -b), (a, -b)], 1):
        axes = (Axis(Constant(kx), cx, eta), Axis(Constant(ky), cx, eta), Axis(Constant(kz), cz, eta))
        out.append(Spring(f"{name}{k}", lower, upper, (x, y, z), (x, y, z), axes))
    return out


def sdof_stack(m=10.0, kz=1e4, cz=0.0, eta=0.0, kx=3e3):
    """One body on 4 symmetric springs at the CM height: z decouples exactly."""
    body = box_body("mass", m, (0.0, 0.0, 0.0))
    springs = four_springs("s", "ground", "mass", 0.0, kx / 4, kx / 4, kz / 4, cz=cz / 4 * 0 + 0, eta=eta)
    springs = [s if not cz else Spring(s.name, s.body_a, s.body_b, s.point_a, s.point_b,
                                        (s.axes[0], s.axes[1], Axis(s.axes[2].stiffness, cz / 4, eta)))
               for s in springs]
    exc = (GroundMotion("z_g", "z"), GroundMotion("x_g", "x"),
           PointLoad("fz", "mass", (0.0, 0.0, 0.0), (0, 0, 1)))
    sens = (Sensor.dof("z", body, "z"), Sensor.dof("a_z", body, "z", "acceleration"))
    return Stack("sdof", (body,), tuple(springs), exc, sens)
