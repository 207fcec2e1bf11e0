"""The control plant of an active stack: disturbances and actuators in, performance and
control sensors out.

An actuator between bodies ``a`` and ``b`` is two point loads, ``+F d`` on ``b`` and
``-F d`` on ``a`` (none on ground); a relative sensor is the difference of two point
sensors, and against ground it subtracts the ground's own motion at that point. So
the plant is an exact linear combination of inputs and outputs of the passive stack
with those point loads and sensors added, and the same combination of the direct
frequency solve is its ground truth.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from reduction.descriptor import DescriptorSystem

from ..model.errors import StackError
from ..model.stack import GROUND, GroundMotion, PointLoad, Sensor, Stack


@dataclass(frozen=True)
class ControlPlant:
    """Generalized plant ``[z; y] = P [w; u]`` of a stack.

    Attributes
    ----------
    stack : Stack
        The passive stack with one point load per actuator end and one point sensor
        per control-sensor end added (names ``act:<actuator>:<body>`` and
        ``cs:<sensor>:<body>``).
    disturbances, actuators, performance, sensors : tuple of str
        Input and output names, in order: ``w`` (ground excitations), ``u``,
        ``z`` (stack sensors), ``y`` (control sensors).
    t_in : ndarray, shape (n_excitations, nw + nu)
    t_out : ndarray, shape (nz + ny, n_sensors)
    d_ground : ndarray, shape (nz + ny, nw + nu)
        Ground motion read by sensors relative to ground.
    """

    stack: Stack
    disturbances: tuple
    actuators: tuple
    performance: tuple
    sensors: tuple
    t_in: np.ndarray
    t_out: np.ndarray
    d_ground: np.ndarray

    @property
    def inputs(self) -> tuple:
        return self.disturbances + self.actuators

    @property
    def outputs(self) -> tuple:
        return self.performance + self.sensors

    @property
    def n_w(self) -> int:
        return len(self.disturbances)

    @property
    def n_z(self) -> int:
        return len(self.performance)

    def realize(self) -> DescriptorSystem:
        """The full-order descriptor realization of the plant (elastomer tables fitted)."""
        from .realization import realize

        return self.combine(realize(self.stack))

    def combine(self, sys_: DescriptorSystem) -> DescriptorSystem:
        """The plant from a realization of :attr:`stack` (inputs and outputs in its order)."""
        B = sys_.B @ self.t_in
        C = self.t_out @ sys_.C
        D = self.t_out @ sys_.D @ self.t_in + self.d_ground
        return DescriptorSystem(sys_.E, sys_.A, B, C, D, sys_.states, self.inputs, self.outputs, sys_.plan)

    def frequency_response(self, f_hz) -> np.ndarray:
        """The plant by the direct frequency solve, shape (nf, nz + ny, nw + nu)."""
        from ..frequency.solve import frequency_response

        H = frequency_response(self.stack, f_hz).values
        return np.einsum("os,fse,ei->foi", self.t_out, H, self.t_in) + self.d_ground[None]

    def noise_asd(self, f_hz) -> np.ndarray:
        """Control-sensor noise ASDs, shape (nf, ny)."""
        byname = {c.name: c for c in self.stack.control_sensors}
        return np.stack([byname[s].noise.at(f_hz) for s in self.sensors], axis=-1)

    def force_limits(self) -> np.ndarray:
        byname = {a.name: a for a in self.stack.actuators}
        return np.array([byname[a].force_limit for a in self.actuators])


def _pick(names, wanted, what, stack):
    if wanted is None:
        return tuple(names)
    out = []
    for w in wanted:
        if w not in names:
            raise StackError(f"stack '{stack.name}': no {what} '{w}' (there are: {', '.join(names) or 'none'})")
        out.append(w)
    return tuple(out)


def _ground_reading(stack: Stack, point, direction, dof: str) -> float:
    """Displacement along ``direction`` at ``point`` per unit ground motion ``dof``."""
    d = np.asarray(direction)
    axis = np.eye(3)["xyz".index(dof[-1])]
    if not dof.startswith("r"):
        return float(d @ axis)
    return float(d @ np.cross(axis, np.asarray(point) - np.asarray(stack.ground_reference)))


def control_plant(stack: Stack, disturbances=None, performance=None, actuators=None, sensors=None) -> ControlPlant:
    """The generalized plant of ``stack`` for feedback design.

    Parameters
    ----------
    stack : Stack
        With actuators and control sensors.
    disturbances : list of str, optional
        Ground excitations (default: all of the stack's ground excitations).
    performance : list of str, optional
        Stack sensors that measure performance (default: all).
    actuators, sensors : list of str, optional
        Which actuators and control sensors close the loop (default: all).

    Raises
    ------
    StackError
        Naming the unknown signal, or a stack without actuators or control sensors.
    """
    if not stack.actuators or not stack.control_sensors:
        raise StackError(f"stack '{stack.name}': a control plant needs [[actuator]] and [[control_sensor]] entries")
    ground = [e.name for e in stack.excitations if isinstance(e, GroundMotion)]
    w = _pick(ground, disturbances, "ground excitation", stack)
    z = _pick([s.name for s in stack.sensors], performance, "sensor", stack)
    u = _pick([a.name for a in stack.actuators], actuators, "actuator", stack)
    y = _pick([c.name for c in stack.control_sensors], sensors, "control sensor", stack)
    acts = {a.name: a for a in stack.actuators}
    css = {c.name: c for c in stack.control_sensors}
    loads, extra_sensors = [], []
    in_cols = {}     # added excitation name -> (input column, sign)
    for j, name in enumerate(u):
        a = acts[name]
        for body, sign in ((a.body_b, 1.0), (a.body_a, -1.0)):
            if body != GROUND:
                lname = f"act:{name}:{body}"
                loads.append(PointLoad(lname, body, a.point, a.direction))
                in_cols[lname] = (len(w) + j, sign)
    out_rows = {}
    d_ground = np.zeros((len(z) + len(y), len(w) + len(u)))
    for i, name in enumerate(y):
        c = css[name]
        if c.reference == GROUND and c.quantity != "displacement":
            raise StackError(f"control sensor '{name}': a {c.quantity} relative to ground needs the ground's "
                             f"{c.quantity} as input; use quantity = \"displacement\" or an inertial sensor")
        for body, sign in ((c.body, 1.0), (c.reference, -1.0)):
            if body is None:
                continue
            if body == GROUND:
                for k, wn in enumerate(w):
                    e = next(e for e in stack.excitations if e.name == wn)
                    d_ground[len(z) + i, k] -= _ground_reading(stack, c.point, c.direction, e.dof)
                continue
            sname = f"cs:{name}:{body}"
            extra_sensors.append(Sensor(sname, body, "point", c.point, c.direction, c.quantity))
            out_rows[sname] = (len(z) + i, sign)
    aug = replace(stack, excitations=stack.excitations + tuple(loads),
                  sensors=stack.sensors + tuple(extra_sensors), tfs=())
    t_in = np.zeros((len(aug.excitations), len(w) + len(u)))
    for k, e in enumerate(aug.excitations):
        if e.name in w:
            t_in[k, w.index(e.name)] = 1.0
        elif e.name in in_cols:
            col, sign = in_cols[e.name]
            t_in[k, col] = sign
    t_out = np.zeros((len(z) + len(y), len(aug.sensors)))
    for k, s in enumerate(aug.sensors):
        if s.name in z:
            t_out[z.index(s.name), k] = 1.0
        elif s.name in out_rows:
            row, sign = out_rows[s.name]
            t_out[row, k] = sign
    return ControlPlant(aug, w, u, z, y, t_in, t_out, d_ground)
