"""Full-order baselines on the same weighted problem: python-control's ``hinfsyn`` and LQG.

The generalized plant has inputs ``[w~, n~, u]`` and outputs ``[W_p z, W_u u, y]`` with
``w = W_d w~`` and sensor noise ``W_n n~`` — exactly the channels whose worst-case gain
:func:`ssstack.control.design.design` minimises, so the gammas compare. hinfsyn needs
python-control (a test extra); LQG uses SciPy's Riccati solvers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from reduction.descriptor import DescriptorSystem

from .controller import Controller
from .loops import closed_loop
from .metrics import weighted_hinf
from .spec import ControlSpec


@dataclass(frozen=True)
class Baseline:
    """A full-order controller and what it achieves on the full model."""

    method: str
    controller: Controller
    gamma: float
    gamma_synthesis: float
    design_time_s: float
    stable_on_full_model: bool

    @property
    def order(self) -> int:
        return self.controller.order


def generalized_plant(red: DescriptorSystem, spec: ControlSpec, n_w: int, n_z: int):
    """``(A, B1, B2, C1, C2, D11, D12, D21, D22)`` of the weighted generalized plant."""
    sys_, _ = red.eliminate_algebraic()
    A = np.linalg.solve(sys_.E, sys_.A)
    B = np.linalg.solve(sys_.E, sys_.B)
    C, D = sys_.C, sys_.D
    ny = C.shape[0] - n_z
    nu = B.shape[1] - n_w
    Bw, Bu, Cz, Cy = B[:, :n_w] * spec.w_disturbance, B[:, n_w:], C[:n_z], C[n_z:]
    Dzw, Dzu = D[:n_z, :n_w] * spec.w_disturbance, D[:n_z, n_w:]
    Dyw, Dyu = D[n_z:, :n_w] * spec.w_disturbance, D[n_z:, n_w:]
    Wp = spec.w_performance.system(n_z)
    n, k = A.shape[0], Wp.order
    # W_p driven by z = Cz x + Dzw w~ + Dzu u
    Ag = np.block([[A, np.zeros((n, k))], [Wp.B @ Cz, Wp.A]])
    B1 = np.block([[Bw, np.zeros((n, ny))], [Wp.B @ Dzw, np.zeros((k, ny))]])
    B2 = np.vstack([Bu, Wp.B @ Dzu])
    C1 = np.block([[Wp.D @ Cz, Wp.C], [np.zeros((nu, n + k))]])
    D11 = np.block([[Wp.D @ Dzw, np.zeros((n_z, ny))], [np.zeros((nu, n_w + ny))]])
    D12 = np.vstack([Wp.D @ Dzu, spec.w_effort * np.eye(nu)])
    C2 = np.hstack([Cy, np.zeros((ny, k))])
    D21 = np.hstack([Dyw, spec.w_noise * np.eye(ny)])
    D22 = Dyu
    return Ag, B1, B2, C1, C2, D11, D12, D21, D22


def _controller(A, B, C, D, plant_sys, n_w, n_z, method):
    return Controller(np.asarray(A, float), np.asarray(B, float), np.asarray(C, float), np.asarray(D, float),
                      tuple(plant_sys.outputs[n_z:]), tuple(plant_sys.inputs[n_w:]), method)


def hinfsyn_baseline(red, full, spec: ControlSpec, plant) -> Baseline:
    """python-control's full-order ``hinfsyn`` (slycot SB10AD) on the reduced plant."""
    import control

    n_w, n_z = plant.n_w, plant.n_z
    A, B1, B2, C1, C2, D11, D12, D21, D22 = generalized_plant(red, spec, n_w, n_z)
    # normalise: u~ = W_u u and y~ = y / W_n give D12' D12 = I and D21 D21' ~ I; without it the
    # Riccati equations of a plant in N and m are too badly scaled for SB10AD to be trusted
    su, sy = 1.0 / spec.w_effort, 1.0 / spec.w_noise
    B2s, D12s, C2s, D21s, D22s = B2 * su, D12 * su, C2 * sy, D21 * sy, D22 * su * sy
    P = control.ss(A, np.hstack([B1, B2s]), np.vstack([C1, C2s]), np.block([[D11, D12s], [D21s, D22s]]))
    t0 = time.perf_counter()
    K, _, gam, _ = control.hinfsyn(P, C2.shape[0], B2.shape[1])
    dt = time.perf_counter() - t0
    # u = su u~ = su K~ y~ = su K~ sy y
    ctrl = _controller(K.A, K.B * sy, K.C * su, K.D * su * sy, red, n_w, n_z, "hinfsyn")
    cl = closed_loop(full, ctrl, n_w, n_z)
    ok = cl.is_stable()
    return Baseline("hinfsyn", ctrl, weighted_hinf(cl, spec, plant) if ok else float("inf"), float(gam), dt, ok)


def lqg_baseline(red, full, spec: ControlSpec, plant) -> Baseline:
    """LQG on the same weights: LQR of ``|W_p z|^2 + |W_u u|^2`` (with its cross term), Kalman
    filter with unit ``w~`` and noise intensity ``W_n^2``; Riccati equations by SciPy."""
    import scipy.linalg

    n_w, n_z = plant.n_w, plant.n_z
    A, B1, B2, C1, C2, D11, D12, D21, D22 = generalized_plant(red, spec, n_w, n_z)
    ny = C2.shape[0]
    t0 = time.perf_counter()
    Q, R, N = C1.T @ C1, D12.T @ D12, C1.T @ D12
    X = scipy.linalg.solve_continuous_are(A, B2, Q, R, s=N)
    Kc = np.linalg.solve(R, B2.T @ X + N.T)
    Bw = B1[:, :n_w]
    Rn = spec.w_noise ** 2 * np.eye(ny)
    Y = scipy.linalg.solve_continuous_are(A.T, C2.T, Bw @ Bw.T, Rn)
    L = Y @ C2.T @ np.linalg.inv(Rn)
    Ak = A - B2 @ Kc - L @ C2 + L @ D22 @ Kc
    dt = time.perf_counter() - t0
    ctrl = _controller(Ak, L, -Kc, np.zeros((B2.shape[1], ny)), red, n_w, n_z, "lqg")
    cl = closed_loop(full, ctrl, n_w, n_z)
    ok = cl.is_stable()
    return Baseline("lqg", ctrl, weighted_hinf(cl, spec, plant) if ok else float("inf"), float("nan"), dt, ok)
