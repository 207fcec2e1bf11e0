r"""The closed loop ``u = K (y + n)``: as a descriptor system, and its maps on a frequency grid.

With the plant ``[z; y] = P [w; u]``,

.. math::

    R = (I - K P_{yu})^{-1} K, \quad T_{zw} = P_{zw} + P_{zu} R P_{yw}, \quad
    T_{zn} = P_{zu} R, \quad T_{uw} = R P_{yw}, \quad S = (I - P_{yu} K)^{-1}.
"""

from __future__ import annotations

import numpy as np

from reduction.descriptor import DescriptorSystem
from reduction.interconnect import Realization, lft

from .controller import Controller


def closed_loop(plant: DescriptorSystem, controller: Controller, n_w: int, n_z: int) -> DescriptorSystem:
    """The closed loop ``u = K (y + n)`` of a plant with inputs ``[w, u]`` and outputs ``[z, y]``.

    Inputs ``w`` then sensor noise ``n`` (named ``noise:<sensor>``); outputs ``z``, the
    actuator forces ``u`` and the sensors' true readings ``y`` (without the noise), so the
    sensitivity is ``S = I + T_{y n}``. States: the plant's, then the controller's.

    It is the lower LFT (:func:`reduction.interconnect.lft`) of the plant with inputs
    ``[w, n, u]`` and outputs ``[z, u, y, y + n]``.
    """
    nk = controller.order
    inputs = list(plant.inputs[:n_w]) + [f"noise:{s}" for s in plant.outputs[n_z:]]
    outputs = list(plant.outputs[:n_z]) + list(plant.inputs[n_w:]) + list(plant.outputs[n_z:])
    E, A, B, C, D = lft(_measured_plant(plant, n_w, n_z), controller.system(), len(inputs), len(outputs))
    states = list(plant.states) + [f"controller.{i}" for i in range(nk)]
    return DescriptorSystem(E, A, B, C, D, states, inputs, outputs)


def _measured_plant(plant: DescriptorSystem, n_w: int, n_z: int) -> Realization:
    """The plant with inputs ``[w, n, u]`` and outputs ``[z, u, y, y + n]``."""
    B, C, D = plant.B, plant.C, plant.D
    n, (p, m) = plant.order, plant.shape
    ny, nu = p - n_z, m - n_w
    Bw, Bu, Cz, Cy = B[:, :n_w], B[:, n_w:], C[:n_z], C[n_z:]
    Dzw, Dzu, Dyw, Dyu = D[:n_z, :n_w], D[:n_z, n_w:], D[n_z:, :n_w], D[n_z:, n_w:]
    Bm = np.hstack([Bw, np.zeros((n, ny)), Bu])
    Cm = np.vstack([Cz, np.zeros((nu, n)), Cy, Cy])
    Dm = np.block([[Dzw, np.zeros((n_z, ny)), Dzu],
                   [np.zeros((nu, n_w + ny)), np.eye(nu)],
                   [Dyw, np.zeros((ny, ny)), Dyu],
                   [Dyw, np.eye(ny), Dyu]])
    return Realization(plant.E, plant.A, Bm, Cm, Dm)


def loop_responses(P: np.ndarray, K: np.ndarray, n_w: int, n_z: int) -> dict:
    """Closed-loop responses on a grid from plant ``P`` (nf, nz+ny, nw+nu) and ``K`` (nf, nu, ny)."""
    Pzw, Pzu = P[:, :n_z, :n_w], P[:, :n_z, n_w:]
    Pyw, Pyu = P[:, n_z:, :n_w], P[:, n_z:, n_w:]
    nu, ny = K.shape[1:]
    R = np.linalg.solve(np.eye(nu) - K @ Pyu, K)
    S = np.linalg.inv(np.eye(ny) - Pyu @ K)
    return {"Tzw": Pzw + Pzu @ R @ Pyw, "Tzn": Pzu @ R, "Tuw": R @ Pyw, "Tun": R, "S": S, "Tzw_ol": Pzw,
            "L": Pyu @ K}


def stability(sys_: DescriptorSystem) -> tuple[bool, float]:
    """``(stable, max_pole_real)``: all finite poles in the open left half plane, and the
    largest real part (1/s) among them."""
    p = sys_.poles()
    p = p[np.isfinite(p)]
    return bool(np.all(p.real < 0)), float(p.real.max(initial=-np.inf))
