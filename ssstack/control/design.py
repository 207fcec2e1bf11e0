r"""Active isolation: fixed-structure controller design in CasADi (IPOPT) on a reduced plant,
verified on the full model.

The plant ``[z; y] = P [w; u]`` (:mod:`ssstack.statespace.plant`) is reduced by balanced truncation;
on a log frequency grid the closed loop ``u = K (y + n)`` gives

.. math::

    R = (I - K P_{yu})^{-1} K, \quad T_{zw} = P_{zw} + P_{zu} R P_{yw}, \quad
    T_{zn} = P_{zu} R, \quad T_{uw} = R P_{yw}, \quad S = (I - P_{yu} K)^{-1}.

The design minimises ``gamma``, the weighted worst-case gain
``sigma_max([W_p T_zw W_d, W_p T_zn W_n; W_u T_uw W_d, W_u T_un W_n])`` over the grid, through
an epigraph variable ``t = gamma^2`` subject to

* ``sigma_max(S) <= 1 / modulus_margin`` (the modulus margin),
* ``sigma_max(T_zw) <= a sigma_max(T_zw, open loop)`` (no more than ``a`` amplification),
* each actuator's rms force under the ground spectrum and sensor noise below its limit,
* optionally the rms of the performance outputs from sensor noise below a level,
* optionally (by default for state-space controllers, whose gain sign is free)
  ``sigma_max(P_yu K) <= rolloff`` at the grid's top frequency: the loop has crossed over
  inside the grid, so a high-gain loop of the wrong sign (small ``|S|``, unstable) cannot
  hide above it.

Every ``sigma_max(X) <= b`` is imposed exactly in the limit by cuts: a solve imposes
``|X v| <= b`` for the right singular vectors ``v`` of ``X`` collected so far (``|X v|`` is
``sigma_max`` for the top one, and below it for any other), the top vector at the solution
is added at each grid frequency, and the loop stops when no ``sigma_max`` exceeds its bound
by more than 0.5 %. A state-space controller's rounds move in a trust region around the
best point (see :func:`_solve`).
Closed-loop stability with the full model is a condition for keeping a round's point at all;
a start that ends without a stable point is restarted from another, ``spec.starts`` stable
designs are compared, and a controller that destabilises the full model is an error
(:class:`ControlDesignError`), never a result. State-space controllers start from the filter
design in modal form, so their result is stable and never worse than the filters'.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import numpy as np

from reduction.descriptor import DescriptorSystem

from .structures import FilterController, StateSpaceController, state_space_parameters
from .spec import ControlSpec
from ..model.errors import SsstackError
from ..statespace.plant import ControlPlant, control_plant


class ControlDesignError(SsstackError, RuntimeError):
    """No stabilising controller was found, or the design destabilises the full model."""


@dataclass(frozen=True)
class Controller:
    """A designed controller ``u = K (y + n)``: state space with signal names."""

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    inputs: tuple
    outputs: tuple
    structure: str = ""
    params: np.ndarray = field(default_factory=lambda: np.zeros(0))

    @property
    def order(self) -> int:
        return self.A.shape[0]

    def system(self) -> DescriptorSystem:
        n = self.order
        return DescriptorSystem(np.eye(n), self.A, self.B, self.C, self.D, [f"k{i}" for i in range(n)],
                                self.inputs, self.outputs)

    def response(self, f_hz) -> np.ndarray:
        """``K(i w)``, shape (nf, nu, ny)."""
        w = 2 * np.pi * np.asarray(f_hz, float)
        n = self.order
        if n == 0:
            return np.broadcast_to(self.D, (len(w),) + self.D.shape).astype(complex)
        X = np.linalg.solve(1j * w[:, None, None] * np.eye(n) - self.A, self.B[None])
        return self.C @ X + self.D

    def to_npz(self, path) -> None:
        import io
        from pathlib import Path

        buf = io.BytesIO()
        np.savez(buf, A=self.A, B=self.B, C=self.C, D=self.D, inputs=np.array(self.inputs, dtype=str),
                 outputs=np.array(self.outputs, dtype=str), structure=np.array(self.structure))
        Path(path).write_bytes(buf.getvalue())


def closed_loop(plant: DescriptorSystem, controller: Controller, n_w: int, n_z: int) -> DescriptorSystem:
    """The closed loop ``u = K (y + n)`` of a plant with inputs ``[w, u]`` and outputs ``[z, y]``.

    Inputs ``w`` then sensor noise ``n`` (named ``noise:<sensor>``); outputs ``z``, the
    actuator forces ``u`` and the sensors' true readings ``y`` (without the noise), so the
    sensitivity is ``S = I + T_{y n}``. States: the plant's, then the controller's.
    """
    E, A, B, C, D = plant.E, plant.A, plant.B, plant.C, plant.D
    Bw, Bu = B[:, :n_w], B[:, n_w:]
    Cz, Cy = C[:n_z], C[n_z:]
    Dzw, Dzu, Dyw, Dyu = D[:n_z, :n_w], D[:n_z, n_w:], D[n_z:, :n_w], D[n_z:, n_w:]
    Ak, Bk, Ck, Dk = controller.A, controller.B, controller.C, controller.D
    nu, ny = Dk.shape
    Q = np.linalg.inv(np.eye(nu) - Dk @ Dyu)
    # u = Q (Ck xk + Dk Cy x + Dk Dyw w + Dk n)
    Ux, Uk, Uw, Un = Q @ Dk @ Cy, Q @ Ck, Q @ Dk @ Dyw, Q @ Dk
    # y + n = Cy x + Dyw w + Dyu u + n
    Yx, Yk, Yw, Yn = Cy + Dyu @ Ux, Dyu @ Uk, Dyw + Dyu @ Uw, np.eye(ny) + Dyu @ Un
    nk = Ak.shape[0]
    n = A.shape[0]
    Ecl = np.block([[E, np.zeros((n, nk))], [np.zeros((nk, n)), np.eye(nk)]])
    Acl = np.block([[A + Bu @ Ux, Bu @ Uk], [Bk @ Yx, Ak + Bk @ Yk]])
    Bcl = np.block([[Bw + Bu @ Uw, Bu @ Un], [Bk @ Yw, Bk @ Yn]])
    Ccl = np.block([[Cz + Dzu @ Ux, Dzu @ Uk], [Ux, Uk], [Yx, Yk]])
    Dcl = np.block([[Dzw + Dzu @ Uw, Dzu @ Un], [Uw, Un], [Yw, Yn - np.eye(ny)]])
    states = list(plant.states) + [f"controller.{i}" for i in range(nk)]
    inputs = list(plant.inputs[:n_w]) + [f"noise:{s}" for s in plant.outputs[n_z:]]
    outputs = list(plant.outputs[:n_z]) + list(plant.inputs[n_w:]) + list(plant.outputs[n_z:])
    return DescriptorSystem(Ecl, Acl, Bcl, Ccl, Dcl, states, inputs, outputs)


def loop_responses(P: np.ndarray, K: np.ndarray, n_w: int, n_z: int) -> dict:
    """Closed-loop responses on a grid from plant ``P`` (nf, nz+ny, nw+nu) and ``K`` (nf, nu, ny)."""
    Pzw, Pzu = P[:, :n_z, :n_w], P[:, :n_z, n_w:]
    Pyw, Pyu = P[:, n_z:, :n_w], P[:, n_z:, n_w:]
    nu, ny = K.shape[1:]
    R = np.linalg.solve(np.eye(nu) - K @ Pyu, K)
    S = np.linalg.inv(np.eye(ny) - Pyu @ K)
    return {"Tzw": Pzw + Pzu @ R @ Pyw, "Tzn": Pzu @ R, "Tuw": R @ Pyw, "Tun": R, "S": S, "Tzw_ol": Pzw,
            "L": Pyu @ K}


def _smax(X):
    return np.linalg.svd(X, compute_uv=False)[..., 0]


@dataclass(frozen=True)
class Metrics:
    """What a design achieves, computed on one plant (reduced or full, direct solve)."""

    gamma: float
    peak_reduction_db: float
    worst_amplification_db: float
    worst_amplification_hz: float
    modulus_margin: float
    force_rms: tuple
    noise_rms: float
    peaks_hz: tuple


def weighted_matrix(resp: dict, wp, spec: ControlSpec) -> np.ndarray:
    """The weighted closed-loop matrix at each grid frequency (nf, nz+nu, nw+ny)."""
    top = np.concatenate([resp["Tzw"] * spec.w_disturbance, resp["Tzn"] * spec.w_noise], axis=2) * wp[:, None, None]
    bot = np.concatenate([resp["Tuw"] * spec.w_disturbance, resp["Tun"] * spec.w_noise], axis=2) * spec.w_effort
    return np.concatenate([top, bot], axis=1)


def _resonance_peaks(f, s_ol, f_below):
    """Local maxima of the open-loop worst-case gain below ``f_below`` that stand out (> 1 dB)."""
    i = np.nonzero((s_ol[1:-1] > s_ol[:-2]) & (s_ol[1:-1] >= s_ol[2:]))[0] + 1
    out = []
    for k in i:
        if f[k] >= f_below:
            continue
        lo = s_ol[max(0, np.searchsorted(f, f[k] / 2)):k].min(initial=s_ol[k])
        if 20 * np.log10(s_ol[k] / lo) > 1.0:
            out.append(k)
    return out


def metrics(f, resp: dict, spec: ControlSpec, plant: ControlPlant, gamma: float | None = None) -> Metrics:
    """Peak reduction, amplification, modulus margin, rms force and noise on grid ``f``.

    Peak reduction: for each open-loop resonance below ``peak_below`` (local maxima of
    ``sigma_max(T_zw)``), its height minus the largest closed-loop ``sigma_max(T_zw)`` within
    a factor sqrt(2) of its frequency; the smallest of these. Amplification: the largest
    ``sigma_max(T_zw, closed) / sigma_max(T_zw, open)`` on the grid.
    """
    s_ol = _smax(resp["Tzw_ol"])
    s_cl = _smax(resp["Tzw"])
    peaks = _resonance_peaks(f, s_ol, spec.peak_below)
    red = []
    for k in peaks:
        band = (f >= f[k] / np.sqrt(2)) & (f <= f[k] * np.sqrt(2))
        red.append(20 * np.log10(s_ol[k] / s_cl[band].max()))
    ratio = 20 * np.log10(s_cl / s_ol)
    j = int(np.argmax(ratio))
    mm = 1.0 / _smax(resp["S"]).max()
    fr, nr = _rms(f, resp, spec, plant)
    if gamma is None:
        gamma = float(_smax(weighted_matrix(resp, spec.w_performance.at(f), spec)).max())
    return Metrics(float(gamma), float(min(red)) if red else float("nan"), float(ratio[j]), float(f[j]), float(mm),
                   tuple(float(x) for x in fr), float(nr), tuple(float(f[k]) for k in peaks))


def _df(f):
    """Trapezoid weights of a grid."""
    d = np.zeros_like(f)
    d[1:] += np.diff(f) / 2
    d[:-1] += np.diff(f) / 2
    return d


def _ground_asd(spec: ControlSpec, plant: ControlPlant, f):
    from ..frequency.noise import ground_asd

    asd = np.nan_to_num(ground_asd(spec.ground, f), nan=0.0)     # outside the spectrum's band: not counted
    rot = np.array([d.split("_")[0].startswith("r") for d in
                    (next(e.dof for e in plant.stack.excitations if e.name == w) for w in plant.disturbances)])
    return np.where(rot[None, :], 0.0, asd[:, None])    # rotations of the ground: not in the spectrum


def _rms(f, resp, spec, plant):
    df = _df(f)
    G = _ground_asd(spec, plant, f)
    N = plant.noise_asd(f)
    fp = np.einsum("f,fuw,fw->u", df, np.abs(resp["Tuw"]) ** 2, G ** 2) + \
        np.einsum("f,fun,fn->u", df, np.abs(resp["Tun"]) ** 2, N ** 2)
    nz = np.einsum("f,fzn,fn->z", df, np.abs(resp["Tzn"]) ** 2, N ** 2)
    return np.sqrt(fp), float(np.sqrt(nz.max(initial=0.0)))


# -- the NLP -------------------------------------------------------------------------------

def _emb(re, im):
    import casadi as ca
    return ca.vertcat(ca.horzcat(re, -im), ca.horzcat(im, re))


def _constraint_function(ctrl, nw, nu, nz, ny, spec, n_cuts, gauss_newton=()):
    """A CasADi function at one frequency: ``(x, t, data, cuts) -> (g, force^2 df, noise^2 df)``.

    With ``gauss_newton`` (``"cuts"``, ``"rms"`` or both) it also gives the residual vectors whose
    squared norms the cut and the rms terms are, and the transposed Jacobians (``n_params`` rows)
    of those asked for (the others empty): every requirement is
    ``|r(x)|^2 <= b`` (less ``t`` for the weighted gain), so ``2 sum_j lambda_j J_j^T J_j`` is a
    positive semidefinite Hessian of the Lagrangian (see `_gauss_newton_hessian`).

    ``data`` holds ``w``, ``W_p(i w)`` (re, im), the four plant blocks (re, im, column-major),
    ``sqrt(df) * ground ASD`` (nw), ``sqrt(df) * noise ASD`` (ny), ``1 / bound`` of the
    amplification and of the roll-off; ``cuts`` holds ``n_cuts`` right singular vectors (re,
    im) for each of the weighted matrix M, the sensitivity S, ``T_zw`` and the loop ``P_yu K``.
    """
    import casadi as ca

    x = ca.SX.sym("x", ctrl.n_params)
    t = ca.SX.sym("t")
    sizes = {"Pzw": (nz, nw), "Pzu": (nz, nu), "Pyw": (ny, nw), "Pyu": (ny, nu)}
    n_data = 3 + sum(2 * a * b for a, b in sizes.values()) + nw + ny + 2
    d = ca.SX.sym("d", n_data)
    i = 3
    blk = {}
    for k, (a, b) in sizes.items():
        blk[k] = (ca.reshape(d[i:i + a * b], a, b), ca.reshape(d[i + a * b:i + 2 * a * b], a, b))
        i += 2 * a * b
    g_w = ca.repmat(d[i:i + nw].T, nu, 1)
    i += nw
    g_n = d[i:i + ny].T
    i += ny
    inv_amp, inv_l = d[i], d[i + 1]
    w, wp = d[0], (d[1], d[2])
    Kre, Kim = ctrl.response(x, w)
    K = (ca.vertcat(*[ca.horzcat(*row) for row in Kre]), ca.vertcat(*[ca.horzcat(*row) for row in Kim]))

    def mul(a, b):
        return a[0] @ b[0] - a[1] @ b[1], a[0] @ b[1] + a[1] @ b[0]

    def solve(Q, Rhs):
        X = ca.solve(_emb(*Q), ca.vertcat(*Rhs))
        n = Q[0].shape[0]
        return X[:n, :], X[n:, :]

    KP = mul(K, blk["Pyu"])
    R = solve((ca.SX.eye(nu) - KP[0], -KP[1]), K)
    PK = mul(blk["Pyu"], K)
    S = solve((ca.SX.eye(ny) - PK[0], -PK[1]), (ca.SX.eye(ny), ca.SX.zeros(ny, ny)))
    Tuw = mul(R, blk["Pyw"])
    Tzn = mul(blk["Pzu"], R)
    PRP = mul(Tzn, blk["Pyw"])
    Tzw = (blk["Pzw"][0] + PRP[0], blk["Pzw"][1] + PRP[1])
    top = (ca.horzcat(Tzw[0] * spec.w_disturbance, Tzn[0] * spec.w_noise),
           ca.horzcat(Tzw[1] * spec.w_disturbance, Tzn[1] * spec.w_noise))
    top = mul((wp[0] * ca.SX.eye(nz), wp[1] * ca.SX.eye(nz)), top)
    M = (ca.vertcat(top[0], ca.horzcat(Tuw[0] * spec.w_disturbance, R[0] * spec.w_noise) * spec.w_effort),
         ca.vertcat(top[1], ca.horzcat(Tuw[1] * spec.w_disturbance, R[1] * spec.w_noise) * spec.w_effort))
    shapes = (("M", M, nz + nu, nw + ny), ("S", S, ny, ny), ("T", Tzw, nz, nw), ("L", PK, ny, ny))
    n_c = sum(2 * q for _, _, p, q in shapes)
    c = ca.SX.sym("c", n_c * n_cuts)
    scale = {"M": 1, "S": 1, "T": inv_amp, "L": inv_l}
    g, res, jac = [], [], []
    if gauss_newton:
        # dY = A_Y dK B_Y for every closed-loop map Y (U = (I - K P_yu)^-1 = I + R P_yu):
        # dR = U dK S, dS = S P_yu dK S, dT_zw = P_zu U dK S P_yw, dL = P_yu dK, and M's blocks
        U = (ca.SX.eye(nu) + mul(R, blk["Pyu"])[0], mul(R, blk["Pyu"])[1])
        PzuU = mul(blk["Pzu"], U)
        SPyw = mul(S, blk["Pyw"])
        wp_nz = (wp[0] * ca.SX.eye(nz), wp[1] * ca.SX.eye(nz))
        WPU = mul(wp_nz, PzuU)
        left = {"M": (ca.vertcat(WPU[0], U[0] * spec.w_effort), ca.vertcat(WPU[1], U[1] * spec.w_effort)),
                "S": mul(S, blk["Pyu"]), "T": PzuU, "L": blk["Pyu"]}
        right = {"M": (ca.horzcat(SPyw[0] * spec.w_disturbance, S[0] * spec.w_noise),
                       ca.horzcat(SPyw[1] * spec.w_disturbance, S[1] * spec.w_noise)),
                 "S": S, "T": SPyw, "L": (ca.SX.eye(ny), ca.SX.zeros(ny, ny))}
        dKr, dKi = ca.jacobian(ca.vec(K[0]), x), ca.jacobian(ca.vec(K[1]), x)    # (nu ny) x n, column-major

        def dK_times(b):
            """``dK/dx b`` for a complex ny-vector b: (re, im), nu x n."""
            zr, zi = 0, 0
            for col in range(ny):
                Br, Bi = dKr[col * nu:(col + 1) * nu, :], dKi[col * nu:(col + 1) * nu, :]
                zr = zr + Br * b[0][col] - Bi * b[1][col]
                zi = zi + Br * b[1][col] + Bi * b[0][col]
            return zr, zi

        def d_of(Amat, b, sc=1):
            """Transposed real Jacobian of ``[Re; Im](A dK b) * sc``: n x 2 rows(A)."""
            J = mul(Amat, dK_times(b))
            return ca.vertcat(J[0], J[1]).T * sc
    j = 0
    for r in range(n_cuts):
        for name, X, p, q in shapes:
            v = (c[j:j + q], c[j + q:j + 2 * q])
            j += 2 * q
            a = X[0] @ v[0] - X[1] @ v[1]
            b = X[0] @ v[1] + X[1] @ v[0]
            q2 = ca.sumsqr(a) + ca.sumsqr(b)          # |X v|^2 <= sigma_max(X)^2, equal for the top v
            g.append({"M": q2 - t, "S": q2, "T": q2 * inv_amp * inv_amp, "L": q2 * inv_l * inv_l}[name])
            res.append(ca.vertcat(a, b) * scale[name])
            if "cuts" in gauss_newton:
                Bv = mul(right[name], v)
                jac.append(d_of(left[name], Bv, scale[name]))
    g_nu, g_nz = ca.repmat(g_n, nu, 1), ca.repmat(g_n, nz, 1)
    f_parts = (Tuw[0] * g_w, Tuw[1] * g_w, R[0] * g_nu, R[1] * g_nu)
    n_parts = (Tzn[0] * g_nz, Tzn[1] * g_nz)
    force = sum(ca.sum2(q ** 2) for q in f_parts)
    noise = sum(ca.sum2(q ** 2) for q in n_parts)
    outs = [ca.vertcat(*g), force, noise]
    if gauss_newton:
        # residual rows: per cut and requirement; then per actuator its force terms, per z its noise terms
        rms = [ca.horzcat(*f_parts)[i, :].T for i in range(nu)] + [ca.horzcat(*n_parts)[k, :].T for k in range(nz)]
        r_cuts = ca.vertcat(*res) if res else ca.SX(0, 1)
        r_rms = ca.vertcat(*rms)
        # the rms rows' Jacobians, column by column: dT_uw[:, c] = U dK (S P_yw)[:, c],
        # dR[:, c] = U dK S[:, c], dT_zn[:, c] = P_zu U dK S[:, c]
        jr = []
        if "rms" in gauss_newton:
            cols_w = [d_of(U, (SPyw[0][:, k], SPyw[1][:, k])) for k in range(nw)]      # n x 2 nu
            cols_n = [d_of(U, (S[0][:, k], S[1][:, k])) for k in range(ny)]
            cols_z = [d_of(PzuU, (S[0][:, k], S[1][:, k])) for k in range(ny)]         # n x 2 nz
        for i in range(nu if "rms" in gauss_newton else 0):
            jr += [cols_w[k][:, i] * g_w[i, k] for k in range(nw)]
            jr += [cols_w[k][:, nu + i] * g_w[i, k] for k in range(nw)]
            jr += [cols_n[k][:, i] * g_n[k] for k in range(ny)]
            jr += [cols_n[k][:, nu + i] * g_n[k] for k in range(ny)]
        for i in range(nz if "rms" in gauss_newton else 0):
            jr += [cols_z[k][:, i] * g_n[k] for k in range(ny)]
            jr += [cols_z[k][:, nz + i] * g_n[k] for k in range(ny)]
        outs += [r_cuts, r_rms, ca.horzcat(*jac) if jac and "cuts" in gauss_newton else ca.SX(ctrl.n_params, 0),
                 ca.horzcat(*jr) if "rms" in gauss_newton else ca.SX(ctrl.n_params, 0)]
    return ca.Function("at_f", [x, t, d, c], outs)


def _derivative_functions(ctrl, xt, g_expr, dims, spec, n_cuts, data, all_cuts, idx, nf, n_cut_g, rms_on, limits):
    """IPOPT's ``jac_g``, ``(x, p) -> (g, dg/dx)``, and ``hess_lag``, ``(x, p, lam_f, lam_g) ->
    triu(H)``, from the residuals and their Jacobians (`_constraint_function`): ``dg_j/dx =
    2 J_j^T r_j`` (less ``dt`` for the weighted gain) and the Gauss-Newton Hessian
    (`_gauss_newton_hessian`), one evaluation of the residual map each.

    The constraints ``g_expr`` are ordered as `_solve` builds them: the cuts at the frequencies
    ``idx``, then (when ``rms_on``) the force rms of each actuator with a finite limit, then the
    noise rms of each performance output.
    """
    import casadi as ca

    nw, nu, nz, ny = dims
    n = ctrl.n_params
    X = xt[:n]
    t = xt[n]
    n_on = len(idx)
    sizes = {"M": nz + nu, "S": ny, "T": nz, "L": ny}
    row_of_cut = []
    for r in range(n_cuts):
        for k, name in enumerate("MSTL"):
            row_of_cut += [4 * r + k] * (2 * sizes[name])
    n_per = 4 * n_cuts
    F = _constraint_function(ctrl, nw, nu, nz, ny, spec, n_cuts, gauss_newton=("cuts",)).map(n_on, "serial")
    out = F(X, t, data[:, idx], all_cuts[:, idx])
    r_cuts, JT_cuts = out[3], out[5]
    fin = np.isfinite(limits)
    n_force = int(fin.sum()) if (spec.force_rms and rms_on and fin.any()) else 0
    n_noise = nz if (spec.noise_rms is not None and rms_on) else 0
    n_g = n_cut_g + n_force + n_noise
    p = ca.MX.sym("p", 0)
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", n_g)

    def aggregate(JT, r, rows, n_req, n_rep):
        """``2 sum_k JT[:, k] r[k]`` per requirement: n x (n_req * n_rep)."""
        R = len(rows)
        k = np.arange(R * n_rep)
        col = (k // R) * n_req + np.asarray(rows)[k % R]
        agg = ca.DM.triplet(k.tolist(), col.tolist(), ca.DM.ones(len(k)), R * n_rep, n_req * n_rep)
        return ca.mtimes(JT * ca.repmat(2 * ca.vec(r).T, n, 1), agg)

    grads = [aggregate(JT_cuts, r_cuts, row_of_cut, n_per, n_on).T]
    JT_rms, row_of_rms, weights = None, [], None
    if n_force or n_noise:
        F0 = _constraint_function(ctrl, nw, nu, nz, ny, spec, 0, gauss_newton=("rms",)).map(nf, "serial")
        out0 = F0(X, t, data, np.zeros((0, nf)))
        r_rms, JT_rms = out0[4], out0[6]
        for i in range(nu):
            row_of_rms += [i] * (2 * (nw + ny))
        for k in range(nz):
            row_of_rms += [nu + k] * (2 * ny)
        per = ca.mtimes(aggregate(JT_rms, r_rms, row_of_rms, nu + nz, nf),
                        ca.DM(np.tile(np.eye(nu + nz), (nf, 1))))          # summed over frequencies
        w = [ca.MX(0)] * (nu + nz)
        pos = n_cut_g
        for i in np.nonzero(fin)[0] if n_force else []:
            w[i] = lam_g[pos] / limits[i] ** 2
            grads.append(per[:, int(i)].T / limits[i] ** 2)
            pos += 1
        for k in range(n_noise):
            w[nu + k] = lam_g[pos] / spec.noise_rms ** 2
            grads.append(per[:, nu + k].T / spec.noise_rms ** 2)
            pos += 1
        weights = ca.vertcat(*w)
    dt = np.zeros((n_g, 1))
    dt[np.arange(0, n_cut_g, n_per)[:, None] + 4 * np.arange(n_cuts)[None, :], 0] = -1.0     # M: q2 - t
    J = ca.horzcat(ca.vertcat(*grads), ca.DM(dt))
    jac_g = ca.Function("design_jac_g", [xt, p], [g_expr, J])
    H = _gauss_newton_hessian(JT_cuts, np.array(row_of_cut, int), n_on, JT_rms, np.array(row_of_rms, int), nf,
                              lam_g, n_cut_g, weights)
    Hx = ca.MX(n + 1, n + 1)
    Hx[:n, :n] = H
    return jac_g, ca.Function("design_hess_lag", [xt, p, lam_f, lam_g], [ca.triu(Hx)])


def _gauss_newton_hessian(JT_cuts, row_of_cut, n_on, JT_rms, row_of_rms, nf, lam_g, n_cut_g, rms_weights):
    """``2 sum_j lambda_j J_j^T J_j`` over the cut and rms requirements (an MX expression).

    ``JT_cuts`` (n x rows*n_on) and ``JT_rms`` (n x rows*nf) are the mapped transposed residual
    Jacobians; ``row_of_cut[k]`` / ``row_of_rms[k]`` the requirement (index into the per-frequency
    cut constraints, or into the rms constraints) that residual row ``k`` belongs to;
    ``rms_weights`` (MX, one per rms residual row's requirement) the multipliers of the rms
    constraints over their bounds.
    """
    import casadi as ca

    n_g = n_cut_g // max(n_on, 1) if n_on else 0
    H = 0
    if n_on and len(row_of_cut):
        E = np.zeros((len(row_of_cut), n_g))
        E[np.arange(len(row_of_cut)), row_of_cut] = 2.0
        W = ca.mtimes(ca.DM(E), ca.reshape(lam_g[:n_cut_g], n_g, n_on))
        w = ca.vec(W).T
        H = ca.mtimes(JT_cuts * ca.repmat(w, JT_cuts.shape[0], 1), JT_cuts.T)
    if JT_rms is not None and len(row_of_rms):
        E = np.zeros((len(row_of_rms), rms_weights.shape[0]))
        E[np.arange(len(row_of_rms)), row_of_rms] = 2.0
        w = ca.repmat(ca.mtimes(ca.DM(E), rms_weights), nf, 1).T
        H = H + ca.mtimes(JT_rms * ca.repmat(w, JT_rms.shape[0], 1), JT_rms.T)
    return H


def _frequency_data(P, f, spec, plant, ol_smax):
    """The ``data`` columns of `_constraint_function`, one per grid frequency."""
    nz, nw = plant.n_z, plant.n_w
    nf = len(f)
    wp = spec.w_performance.at(f)
    amp = 10 ** (spec.max_amplification_db / 20) * 0.97
    df = _df(f)
    Gs = np.sqrt(df)[:, None] * _ground_asd(spec, plant, f)
    Ns = np.sqrt(df)[:, None] * plant.noise_asd(f)
    blocks = [P[:, :nz, :nw], P[:, :nz, nw:], P[:, nz:, :nw], P[:, nz:, nw:]]
    cols = [2 * np.pi * f, wp.real, wp.imag]
    for b in blocks:
        flat = b.transpose(0, 2, 1).reshape(nf, -1)         # column-major, as ca.reshape
        cols += [flat.real.T, flat.imag.T]
    inv_l = np.zeros(nf)
    if spec.rolloff is not None:
        inv_l[-1] = 1.0 / spec.rolloff      # the loop gain at the grid's top frequency
    return np.vstack([np.atleast_2d(c) for c in cols] + [Gs.T, Ns.T, np.atleast_2d(1 / (amp * ol_smax)),
                                                        np.atleast_2d(inv_l)])


def _top_pairs(X, k=1):
    """The top ``k`` singular pairs of each X[f]: (u, v) with ``X v = sigma u``."""
    U, _, Vh = np.linalg.svd(X)
    return [(U[:, :, i], Vh[:, i, :].conj()) for i in range(min(k, min(X.shape[1:])))]


def _solve(ctrl, x0, P, f, spec, plant, ol_smax, verbose=False, max_rounds=10, accept=None, trust=None):
    """Cutting-plane rounds of IPOPT; returns (x, gamma, rounds).

    The answer is the best round that meets the requirements (within 0.5 %) and that
    ``accept(x)`` (the closed loop's stability) allows; the last round if none does.

    With ``trust`` (a step scale per parameter) each round is confined to a box of
    ``radius * trust`` around the best point so far: the radius doubles after a round that
    improves on it and halves after one that does not (whose cuts are kept). Without it a
    MIMO state space, whose parameters can move far, leaves the few cuts of the first rounds
    far behind (gamma 0.49 against 0.07 predicted on the 40 m stack).
    """
    import casadi as ca

    nz, nw = plant.n_z, plant.n_w
    ny, nu = len(plant.sensors), len(plant.actuators)
    nf = len(f)
    wp = spec.w_performance.at(f)
    amp = 10 ** (spec.max_amplification_db / 20) * 0.97
    s_max = 1 / spec.modulus_margin * 0.97
    limits = plant.force_limits()
    data = _frequency_data(P, f, spec, plant, ol_smax)
    inv_l = data[-1]
    lo, hi = ctrl.bounds()
    x = np.asarray(x0, float)
    cuts = []          # per round: (nf, n_c) array
    gamma, rounds = np.inf, 0
    best = (np.inf, None)

    def numeric(xv):
        A, B, C, D = ctrl.realization(xv)
        return loop_responses(P, Controller(A, B, C, D, (), ()).response(f), nw, nz)

    def violation_of(resp):
        """The largest requirement over its bound, squared (1: just met)."""
        v = max((_smax(resp["S"]).max() / s_max) ** 2, ((_smax(resp["Tzw"]) / (amp * ol_smax)).max()) ** 2,
                (_smax(resp["L"][-1:])[0] * inv_l[-1]) ** 2)
        if spec.force_rms:
            fin = np.isfinite(limits)
            v = max(v, ((_rms(f, resp, spec, plant)[0][fin] / limits[fin]) ** 2).max(initial=0.0))
        return v

    def pack(pairs):
        parts = []
        for _, v in pairs:
            parts += [v.real, v.imag]
        return np.hstack(parts)

    center, radius = x, 0.25
    active, rms_active = np.zeros(nf, bool), spec.noise_rms is not None

    def near(resp, level=0.6):
        """Frequencies where a requirement is above ``level`` of its bound (with neighbours),
        and whether an rms requirement is."""
        on = _smax(weighted_matrix(resp, wp, spec)) >= level * max(np.sqrt(t_ref[0]), 1e-300)
        on |= _smax(resp["S"]) >= level * s_max
        on |= _smax(resp["Tzw"]) >= level * amp * ol_smax
        if spec.rolloff is not None:
            on[-1] = True
        grown = on.copy()                     # and their neighbours
        grown[1:] |= on[:-1]
        grown[:-1] |= on[1:]
        on = grown
        fin = np.isfinite(limits)
        rms = bool(spec.force_rms and fin.any()
                   and (_rms(f, resp, spec, plant)[0][fin] / limits[fin]).max(initial=0.0) >= level)
        return on, rms

    t_ref = [np.inf]
    if accept is not None:             # the start itself, if it meets the requirements
        resp = numeric(x)
        if violation_of(resp) <= 1.005 ** 2 and accept(x):
            best = (float(_smax(weighted_matrix(resp, wp, spec)).max()), x.copy())
    if trust is not None:
        max_rounds = 3 * max_rounds
    for rounds in range(1, max_rounds + 1):
        resp = numeric(x)
        M = weighted_matrix(resp, wp, spec)
        tops = [_top_pairs(X, 2) for X in (M, resp["S"], resp["Tzw"], resp["L"])]
        for k in range(1 if rounds > 1 else 2):       # the first round takes the top two pairs
            cuts.append(pack([t[min(k, len(t) - 1)] for t in tops]))
        xt = ca.MX.sym("x", ctrl.n_params + 1)
        X, t = xt[:ctrl.n_params], xt[ctrl.n_params]
        all_cuts = np.hstack(cuts).T
        derivs = None
        if trust is None:
            F = _constraint_function(ctrl, nw, nu, nz, ny, spec, len(cuts)).map(nf, "serial")
            G, force, noise = F(X, t, data, all_cuts)
            n_on, rms_on = nf, True
        else:
            # only the frequencies where a requirement is near its bound (at the latest point
            # or at the centre; kept once seen), and the rms integrals only when near theirs:
            # the trust region keeps the others away, the check after the round catches any
            rc = numeric(center)
            t_ref[0] = float(_smax(weighted_matrix(rc, wp, spec)).max() ** 2)
            for r_ in (resp, rc):
                on, near_rms = near(r_)
                active |= on
                rms_active = rms_active or near_rms
            idx = np.nonzero(active)[0].tolist()
            F = _constraint_function(ctrl, nw, nu, nz, ny, spec, len(cuts)).map(len(idx), "serial")
            G, _, _ = F(X, t, data[:, idx], all_cuts[:, idx])
            n_on, rms_on = len(idx), rms_active
            if rms_on:
                F0 = _constraint_function(ctrl, nw, nu, nz, ny, spec, 0).map(nf, "serial")
                _, force, noise = F0(X, t, data, np.zeros((0, nf)))
        g = [ca.vec(G)]
        ubg = [np.tile(np.array([0.0, s_max ** 2, 1.0, 1.0] * len(cuts)), n_on)]
        if spec.force_rms and rms_on:
            fin = np.isfinite(limits)
            if fin.any():
                g.append(ca.sum2(force)[np.nonzero(fin)[0].tolist()] / (limits[fin] ** 2))
                ubg.append(np.ones(int(fin.sum())))
        if spec.noise_rms is not None and rms_on:
            g.append(ca.sum2(noise) / spec.noise_rms ** 2)
            ubg.append(np.ones(nz))
        if trust is None:
            center, lo_r, hi_r = x, lo, hi
        else:
            lo_r = np.maximum(lo, center - radius * trust)
            hi_r = np.minimum(hi, center + radius * trust)
        t0 = t_ref[0] if trust is not None else float(_smax(M).max() ** 2)
        g = ca.vertcat(*g)
        if trust is not None:
            derivs = _derivative_functions(ctrl, xt, g, (nw, nu, nz, ny), spec, len(cuts), data, all_cuts, idx,
                                           nf, int(ubg[0].shape[0]), rms_on, limits)
        nlp = {"x": xt, "f": t / t0, "g": g}
        opts = {"ipopt.print_level": 5 if verbose > 1 else 0, "print_time": False,
                "ipopt.max_iter": 600 if trust is None else 200,
                "ipopt.tol": 1e-7, "ipopt.acceptable_tol": 1e-4, "ipopt.sb": "yes",
                # a state space's trust-region rounds converge with a Gauss-Newton Hessian (with
                # L-BFGS they stalled at the iteration limit; the exact one took 2-3 s an iteration
                # on the 4x4 platform); both it and the Jacobian come from analytic residual Jacobians
                "ipopt.hessian_approximation": "limited-memory" if trust is None else "exact"}
        if derivs is not None:
            opts["jac_g"], opts["hess_lag"] = derivs
        solver = ca.nlpsol("design", "ipopt", nlp, opts)
        ubg = np.concatenate(ubg)
        sol = solver(x0=np.concatenate([center, [t0]]), lbx=np.concatenate([lo_r, [0]]),
                     ubx=np.concatenate([hi_r, [np.inf]]), lbg=np.full(len(ubg), -np.inf), ubg=ubg)
        xn = np.array(sol["x"]).ravel()
        status = solver.stats()["return_status"]
        if not np.all(np.isfinite(xn)):
            break
        x, t_opt = xn[:-1], xn[-1]
        resp = numeric(x)
        gamma = float(_smax(weighted_matrix(resp, wp, spec)).max())
        violation = violation_of(resp)
        excess = max(gamma ** 2 / max(t_opt, 1e-300), violation)
        solved = status in ("Solve_Succeeded", "Solved_To_Acceptable_Level", "Maximum_Iterations_Exceeded")
        # the best point that meets the requirements (within 0.5 %) is the answer if later rounds fail
        # a candidate (better, requirements nearly met) is checked on the full model
        candidate = gamma < best[0] and violation <= 1.1 ** 2
        stable = candidate and (accept is None or accept(x))
        improved = violation <= 1.005 ** 2 and stable
        if verbose:
            tail = "" if trust is None else (f", radius {radius:.3g}, {'better' if improved else 'not better'}"
                                             + (" (unstable on the full model)" if candidate and not stable else ""))
            print(f"round {rounds}: gamma {gamma:.4g}, sqrt(t) {np.sqrt(t_opt):.4g}, excess {excess:.4f}, "
                  f"{status}{tail}")
        gain = 1.0 - gamma / best[0] if np.isfinite(best[0]) else 1.0
        if improved:
            best = (gamma, x.copy())
        if trust is None:
            if excess <= 1.005 ** 2 or not solved:
                break
            continue
        if improved:
            on_box = np.any(np.abs(x - center) >= 0.99 * radius * trust)
            center = x
            if excess <= 1.005 ** 2 and (not on_box or gain < 1e-3):
                break
            radius = min(2 * radius, 8.0)
        elif best[1] is None:
            center = x                  # no feasible point yet: move on from the latest
        elif not stable:
            # no progress, or a closed loop unstable on the full model (which new cuts would not
            # change): a smaller box (the new cuts stay)
            radius *= 0.5
            if radius < 1e-2:
                break
    if best[1] is not None:
        return best[1], best[0], rounds
    return x, gamma, rounds


@dataclass(frozen=True)
class DesignResult:
    """A design, verified.

    Attributes
    ----------
    controller : Controller
    reduced, full : Metrics
        On the reduced design plant (design grid) and on the full model by the direct solve
        (dense grid).
    gamma_full : float
        Weighted H-infinity norm of the full-order closed loop, over all frequencies (exact,
        not on the design grid).
    closed_loop : DescriptorSystem
        The full-order closed loop (inputs w and sensor noise; outputs z and forces).
    stable_on_full_model, stable_on_reduced_model : bool
    design_time_s : float
        The IPOPT solves and their set-up (not the reduction or the verification).
    reduction_time_s : float
    plant_order, reduced_order : int
    iterations : int
        Cutting-plane rounds of the accepted design.
    restarts : int
    max_pole_real : float
        Largest real part of the full closed loop's poles (1/s).
    freq_hz : ndarray
        The dense verification grid.
    responses_full : dict
        Closed-loop responses on it (direct solve).
    state_space_error : float
        Largest difference of the closed loop's state space and the direct solve, relative
        to the largest response (the realization's elastomer fits).
    warm_start_gamma, warm_start_gamma_full : float
        A state space started from the filters: the start's gamma on the design grid, and on
        the full model (the result is the start itself when the full model rates it better).
    """

    controller: Controller
    reduced: Metrics
    full: Metrics
    gamma_full: float
    closed_loop: DescriptorSystem
    stable_on_full_model: bool
    stable_on_reduced_model: bool
    design_time_s: float
    reduction_time_s: float
    plant_order: int
    reduced_order: int
    iterations: int
    restarts: int
    max_pole_real: float
    freq_hz: np.ndarray
    responses_full: dict
    spec: ControlSpec
    plant: ControlPlant
    state_space_error: float = float("nan")
    warm_start_gamma: float = float("nan")
    warm_start_gamma_full: float = float("nan")

    def to_json(self) -> dict:
        m = self.full
        return {"gamma": self.gamma_full, "peak_reduction_db": m.peak_reduction_db,
                "worst_amplification_db": m.worst_amplification_db, "modulus_margin": m.modulus_margin,
                "controller_order": self.controller.order, "design_time_s": self.design_time_s,
                "stable_on_full_model": self.stable_on_full_model,
                "stable_on_reduced_model": self.stable_on_reduced_model,
                "worst_amplification_hz": m.worst_amplification_hz, "force_rms_n": list(m.force_rms),
                "noise_rms": m.noise_rms, "peaks_hz": list(m.peaks_hz), "gamma_grid_reduced": self.reduced.gamma,
                "plant_order": self.plant_order, "reduced_order": self.reduced_order,
                "reduction_time_s": self.reduction_time_s, "iterations": self.iterations,
                "restarts": self.restarts, "max_pole_real": self.max_pole_real,
                "structure": self.controller.structure, "state_space_vs_direct_solve": self.state_space_error,
                "warm_start_gamma_grid": (None if not np.isfinite(self.warm_start_gamma)
                                          else self.warm_start_gamma),
                "warm_start_gamma": (None if not np.isfinite(self.warm_start_gamma_full)
                                     else self.warm_start_gamma_full),
                "targets": {"peak_reduction_db": self.spec.peak_reduction_db,
                            "max_amplification_db": self.spec.max_amplification_db,
                            "modulus_margin": self.spec.modulus_margin}}


def _filters_for(spec: ControlSpec, plant: ControlPlant, P: np.ndarray, f) -> FilterController:
    ny, nu = len(plant.sensors), len(plant.actuators)
    Pyu = P[:, plant.n_z:, plant.n_w:]
    loops = []
    for s, a in spec.loops:
        if s not in plant.sensors:
            raise ControlDesignError(f"{spec.source}: controller.loops: '{s}' is not a control sensor of the plant "
                                     f"({', '.join(plant.sensors)})")
        if a not in plant.actuators:
            raise ControlDesignError(f"{spec.source}: controller.loops: '{a}' is not an actuator of the plant "
                                     f"({', '.join(plant.actuators)})")
        loops.append((plant.sensors.index(s), plant.actuators.index(a)))
    g0 = tuple(float(1.0 / np.median(np.abs(Pyu[:, s, a]))) for s, a in loops)
    f_ref = float(np.sqrt(f[0] * f[-1]))
    return FilterController(tuple(loops), ny, nu, spec.zeros, spec.poles, spec.notches, spec.shared, g0, f_ref,
                            spec.sign)


def _state_space_for(spec: ControlSpec, plant: ControlPlant, P: np.ndarray, f) -> StateSpaceController:
    ny, nu = len(plant.sensors), len(plant.actuators)
    Pyu = P[:, plant.n_z:, plant.n_w:]
    g0 = float(1.0 / np.median(np.abs(Pyu)[np.abs(Pyu) > 0])) if np.any(Pyu) else 1.0
    return StateSpaceController(ny, nu, spec.controller_order, spec.complex_pairs, g0, True, 30.0 * float(f[-1]))


@dataclass(frozen=True)
class _Candidate:
    controller: Controller
    x: np.ndarray
    gamma: float
    rounds: int
    closed_loop: DescriptorSystem
    stable_reduced: bool
    max_pole_real: float


def _search(ctrl, starts, P, f, spec, plant, red, full, verbose=False):
    """Designs from successive starts until ``spec.starts`` are stable on the full model (at most
    ``spec.restarts`` may fail); returns (best candidate, attempts, design time).

    ``starts(attempt, rng)`` gives the start of each attempt.
    """
    nw, nz = plant.n_w, plant.n_z
    ol = _smax(P[:, :nz, :nw])
    rng = np.random.default_rng(spec.seed)

    def controller(x):
        A, B, C, D = ctrl.realization(x)
        return Controller(A, B, C, D, plant.sensors, plant.actuators, spec.structure, x)

    def stable_full(x):
        return _stable(closed_loop(full, controller(x), nw, nz))[0]

    t_design, failures, found = 0.0, [], []
    attempt = -1
    for attempt in range(spec.restarts + spec.starts):
        x0 = starts(attempt, rng)
        t1 = time.perf_counter()
        trust = ctrl.trust_steps(x0) if hasattr(ctrl, "trust_steps") else None
        x, gamma, rounds = _solve(ctrl, x0, P, f, spec, plant, ol, verbose, max_rounds=spec.rounds,
                                  accept=stable_full, trust=trust)
        t_design += time.perf_counter() - t1
        K = controller(x)
        ok_red, _ = _stable(closed_loop(red, K, nw, nz))
        cl = closed_loop(full, K, nw, nz)
        ok_full, pmax = _stable(cl)
        if verbose:
            print(f"{ctrl.__class__.__name__} start {attempt}: gamma {gamma:.4g}, stable reduced {ok_red}, "
                  f"full {ok_full}")
        if ok_full:
            found.append(_Candidate(K, x, gamma, rounds, cl, ok_red, pmax))
            if len(found) == spec.starts:
                break
        else:
            failures.append(f"start {attempt}: {'stable' if ok_red else 'unstable'} on the reduced model, "
                            f"unstable on the full model (max Re(pole) {pmax:.3g} 1/s)")
            if len(failures) > spec.restarts:
                break
    if not found:
        raise ControlDesignError(f"{spec.source}: no stabilising {spec.structure} controller in {attempt + 1} "
                                 "starts: " + "; ".join(failures))
    # the lowest gamma, preferring designs also stable on the reduced model they were designed on
    return min(found, key=lambda c: (not c.stable_reduced, c.gamma)), attempt, t_design


def _stable(sys_: DescriptorSystem):
    p = sys_.poles()
    p = p[np.isfinite(p)]
    return bool(np.all(p.real < 0)), float(p.real.max(initial=-np.inf))


def design_plants(stack, spec: ControlSpec, order: int | None = None):
    """``(plant, full realization, reduced realization, reduction time)`` for a design."""
    from reduction.balanced import balanced_truncation

    plant = control_plant(stack, spec.disturbances, spec.performance, spec.actuators, spec.sensors)
    full = plant.realize()
    t0 = time.perf_counter()
    order = spec.order if order is None else order
    if order and order < full.order:
        red = balanced_truncation(full, order=order, method="truncate").reduced
    else:
        red = full
    return plant, full, red, time.perf_counter() - t0


def design(stack, spec: ControlSpec, *, order: int | None = None, verbose: bool = False,
           verify_points: int = 2000) -> DesignResult:
    """Design a fixed-structure controller on a reduced plant; verify on the full model.

    Parameters
    ----------
    stack : Stack
        With actuators and control sensors.
    spec : ControlSpec
    order : int, optional
        Reduced order to design on (``spec.order`` by default; 0 designs on the full model).

    Raises
    ------
    ControlDesignError
        When no start gives a controller stable on the reduced and the full model.
    """
    plant, full, red, t_red = design_plants(stack, spec, order)
    nw, nz = plant.n_w, plant.n_z
    f = np.geomspace(spec.f_min, spec.f_max, spec.points)
    P = red.freqresp(f)
    t_design, attempts, warm, warm_full, gamma_full = 0.0, 0, float("nan"), float("nan"), float("nan")
    if spec.structure == "filters" or spec.initial == "filters":
        fc = _filters_for(spec, plant, P, f)
        fspec = replace(spec, structure="filters")
        best, attempts, t_design = _search(fc, lambda k, rng: fc.initial(None if k == 0 else rng), P, f, fspec,
                                           plant, red, full, verbose)
    if spec.structure == "state-space":
        ctrl = _state_space_for(spec, plant, P, f)
        if spec.initial == "filters":
            K0, warm = best.controller, best.gamma
            lam = np.linalg.eigvals(K0.A)
            top = float(np.abs(lam).max(initial=0.0)) / (2 * np.pi)
            pairs = max(ctrl.complex_pairs, int(np.sum(lam.imag > 0)))     # the notches' poles, if complex
            if ctrl.order - 2 * pairs >= int(np.sum(lam.imag == 0)):
                ctrl = replace(ctrl, complex_pairs=pairs)
            ctrl = replace(ctrl, f_max=max(ctrl.f_max, 1.01 * top))      # the filters' poles in the bounds
            try:
                x_warm = state_space_parameters(ctrl, K0.A, K0.B, K0.C, K0.D)
            except ValueError as exc:
                raise ControlDesignError(f"{spec.source}: controller.order: cannot start the state space from the "
                                         f"filters ({exc}); raise the order or the complex_pairs") from None

            def starts(k, rng):
                if k == 0:
                    return x_warm
                x = x_warm.copy()
                nb = ctrl.n_real + 2 * ctrl.complex_pairs
                x[nb:] *= 1 + 0.3 * rng.normal(size=len(x) - nb)
                lo, hi = ctrl.bounds()
                return np.clip(x, lo, hi)
        else:
            def starts(k, rng):
                return ctrl.initial(None if k == 0 else rng)
        best, attempts2, t2 = _search(ctrl, starts, P, f, spec, plant, red, full, verbose)
        attempts, t_design = attempts + attempts2, t_design + t2
        if spec.initial == "filters":
            # never worse than the start on the full model: the reduced model's errors can
            # rate a MIMO design well on the grid that the full model rates badly
            A0, B0, C0, D0 = ctrl.realization(x_warm)
            K_w = Controller(A0, B0, C0, D0, plant.sensors, plant.actuators, spec.structure, x_warm)
            cl_w = closed_loop(full, K_w, nw, nz)
            warm_full = _weighted_hinf(cl_w, spec, plant)
            gamma_full = _weighted_hinf(best.closed_loop, spec, plant)
            if not warm_full >= gamma_full:
                if verbose:
                    print(f"the full model rates the start better ({warm_full:.4g}): keeping it")
                best = _Candidate(K_w, x_warm, warm, 0, cl_w, _stable(closed_loop(red, K_w, nw, nz))[0],
                                  _stable(cl_w)[1])
                gamma_full = warm_full
    K, cl, ok_red, pmax, rounds = best.controller, best.closed_loop, best.stable_reduced, best.max_pole_real, \
        best.rounds
    ok_full = True
    Kf = K.response(f)
    m_red = metrics(f, loop_responses(P, Kf, nw, nz), spec, plant)
    fv = np.geomspace(spec.f_min, spec.f_max, verify_points)
    Pv = plant.frequency_response(fv)
    resp_v = loop_responses(Pv, K.response(fv), nw, nz)
    if not np.isfinite(gamma_full):
        gamma_full = _weighted_hinf(cl, spec, plant)
    m_full = metrics(fv, resp_v, spec, plant, gamma=gamma_full)
    # the closed loop's state space against the direct solve
    H_ss = cl.freqresp(fv[::20])[:, :plant.n_z + len(plant.actuators)]
    ref = np.concatenate([np.concatenate([resp_v["Tzw"], resp_v["Tzn"]], axis=2),
                          np.concatenate([resp_v["Tuw"], resp_v["Tun"]], axis=2)], axis=1)[::20]
    ss_err = float(np.max(np.abs(H_ss - ref)) / np.max(np.abs(ref)))
    return DesignResult(K, m_red, m_full, gamma_full, cl, ok_full, ok_red, t_design, t_red, full.order, red.order,
                        rounds, attempts, pmax, fv, resp_v, spec, plant, ss_err, warm, warm_full)


def weighted_system(cl: DescriptorSystem, spec: ControlSpec, n_z: int, n_w: int) -> DescriptorSystem:
    """``diag(W_p, W_u) CL diag(W_d, W_n)`` as a descriptor system."""
    ny = cl.shape[1] - n_w
    cl = cl.select(outputs=list(cl.outputs[:cl.shape[0] - ny]))      # z and u
    p, m = cl.shape
    din = np.diag([spec.w_disturbance] * n_w + [spec.w_noise] * (m - n_w))
    scaled = DescriptorSystem(cl.E, cl.A, cl.B @ din, cl.C, cl.D @ din, cl.states, cl.inputs, cl.outputs)
    Wp = spec.w_performance.system(n_z)
    k = Wp.order
    nu = p - n_z
    # output weight: block diag(W_p I_nz, w_u I_nu)
    E = np.eye(k)
    Bw = np.hstack([Wp.B, np.zeros((k, nu))])
    Cw = np.vstack([Wp.C, np.zeros((nu, k))])
    Dw = np.block([[Wp.D, np.zeros((n_z, nu))], [np.zeros((nu, n_z)), spec.w_effort * np.eye(nu)]])
    W = DescriptorSystem(E, Wp.A, Bw, Cw, Dw)
    return scaled.series(W)


def _weighted_hinf(cl, spec, plant):
    """The weighted closed loop's H-infinity norm; ``inf`` if the closed loop is unstable.

    Stability is decided on the closed loop itself (the caller's pole check); the peak is
    located on a dense log grid with the closed loop's lightly damped pole frequencies added,
    and refined by bounded scalar search around the largest candidates. (The weighted system's
    own eigenvalues near zero are too ill conditioned to decide stability: QZ put a -2.4e-3
    rad/s pole of an LQG loop at +1e-3.)
    """
    from scipy.optimize import minimize_scalar

    ok, _ = _stable(cl)
    if not ok:
        return float("inf")
    ws = weighted_system(cl, spec, plant.n_z, plant.n_w)
    p = cl.poles()
    wn = np.abs(p[(np.abs(p) > 0) & (np.abs(p.real) < 0.5 * np.abs(p))]) / (2 * np.pi)
    f = np.unique(np.concatenate([np.geomspace(1e-4, 1e5, 3000), wn[(wn > 1e-4) & (wn < 1e5)]]))

    def smax(fk):
        return np.linalg.svd(ws.freqresp(np.atleast_1d(fk)), compute_uv=False)[:, 0]

    s_ = smax(f)
    best = float(s_.max())
    for k in np.argsort(s_)[-5:]:
        lo, hi = f[max(k - 1, 0)], f[min(k + 1, len(f) - 1)]
        if hi > lo:
            r = minimize_scalar(lambda x: -smax(10 ** x)[0], bounds=(np.log10(lo), np.log10(hi)),
                                method="bounded", options={"xatol": 1e-6})
            best = max(best, -float(r.fun))
    return best


def write_design(res: DesignResult, out) -> None:
    """Write ``controller.npz``, ``closed_loop.npz`` (as ``ssstack ss``) and ``design.json`` to ``out``;
    all or nothing."""
    import json
    from pathlib import Path

    from ..io.atomic import atomic_directory

    with atomic_directory(Path(out)) as tmp:
        res.controller.to_npz(tmp / "controller.npz")
        res.closed_loop.to_npz(tmp / "closed_loop.npz")
        (tmp / "design.json").write_text(json.dumps(res.to_json(), indent=1), encoding="utf-8")
