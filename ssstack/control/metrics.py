"""What a design achieves: the weighted closed-loop matrix, its peaks and the rms terms on a grid;
the weighted closed loop as a system and its H-infinity norm."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reduction.descriptor import DescriptorSystem
from reduction.norms import hinf_norm

from .spec import ControlSpec
from ..statespace.plant import ControlPlant


def smax(X) -> np.ndarray:
    """The largest singular value of each matrix of a stack ``X[..., :, :]``."""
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


def resonance_peaks(f, s_ol, f_below) -> list:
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
    s_ol = smax(resp["Tzw_ol"])
    s_cl = smax(resp["Tzw"])
    peaks = resonance_peaks(f, s_ol, spec.peak_below)
    red = []
    for k in peaks:
        band = (f >= f[k] / np.sqrt(2)) & (f <= f[k] * np.sqrt(2))
        red.append(20 * np.log10(s_ol[k] / s_cl[band].max()))
    ratio = 20 * np.log10(s_cl / s_ol)
    j = int(np.argmax(ratio))
    mm = 1.0 / smax(resp["S"]).max()
    fr, nr = rms(f, resp, spec, plant)
    if gamma is None:
        gamma = float(smax(weighted_matrix(resp, spec.w_performance.at(f), spec)).max())
    return Metrics(float(gamma), float(min(red)) if red else float("nan"), float(ratio[j]), float(f[j]), float(mm),
                   tuple(float(x) for x in fr), float(nr), tuple(float(f[k]) for k in peaks))


def trapezoid_weights(f) -> np.ndarray:
    """Trapezoid weights of a grid."""
    d = np.zeros_like(f)
    d[1:] += np.diff(f) / 2
    d[:-1] += np.diff(f) / 2
    return d


def disturbance_asd(spec: ControlSpec, plant: ControlPlant, f) -> np.ndarray:
    """The ground's ASD at each disturbance input, (nf, nw): zero outside the spectrum's band
    and for the ground's rotations (not in the spectrum)."""
    from ..frequency.noise import ground_asd

    asd = np.nan_to_num(ground_asd(spec.ground, f), nan=0.0)     # outside the spectrum's band: not counted
    rot = np.array([d.split("_")[0].startswith("r") for d in
                    (next(e.dof for e in plant.stack.excitations if e.name == w) for w in plant.disturbances)])
    return np.where(rot[None, :], 0.0, asd[:, None])    # rotations of the ground: not in the spectrum


def rms(f, resp, spec, plant) -> tuple[np.ndarray, float]:
    """``(force rms per actuator, largest noise rms of a performance output)`` on grid ``f``:
    the forces under the ground spectrum and the sensor noise, the outputs under the noise."""
    df = trapezoid_weights(f)
    G = disturbance_asd(spec, plant, f)
    N = plant.noise_asd(f)
    fp = np.einsum("f,fuw,fw->u", df, np.abs(resp["Tuw"]) ** 2, G ** 2) + \
        np.einsum("f,fun,fn->u", df, np.abs(resp["Tun"]) ** 2, N ** 2)
    nz = np.einsum("f,fzn,fn->z", df, np.abs(resp["Tzn"]) ** 2, N ** 2)
    return np.sqrt(fp), float(np.sqrt(nz.max(initial=0.0)))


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


def weighted_hinf(cl: DescriptorSystem, spec: ControlSpec, plant: ControlPlant) -> float:
    """The weighted closed loop's H-infinity norm (:func:`reduction.norms.hinf_norm`); ``inf``
    if the closed loop is unstable.

    Stability is decided on the closed loop's poles (and the weight's), not on the weighted
    system's own eigenvalues, whose values near zero are too ill conditioned for it (QZ put a
    -2.4e-3 rad/s pole of an LQG loop at +1e-3). The peak is located on a dense log grid with
    the closed loop's lightly damped pole frequencies added.
    """
    p = cl.poles()
    ws = weighted_system(cl, spec, plant.n_z, plant.n_w)
    wn = np.abs(p[(np.abs(p) > 0) & (np.abs(p.real) < 0.5 * np.abs(p))]) / (2 * np.pi)
    f = np.unique(np.concatenate([np.geomspace(1e-4, 1e5, 3000), wn[(wn > 1e-4) & (wn < 1e5)]]))
    weight_poles = spec.w_performance.system(plant.n_z).poles()
    return hinf_norm(ws, grid=f, poles=np.concatenate([p, weight_poles]), unstable="inf")[0]
