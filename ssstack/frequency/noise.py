r"""Ground-noise budgets: a ground-motion spectrum through the stack to its sensors.

Ground spectra:

* Peterson's (1993) New Low and New High Noise Models, from the published
  coefficients: acceleration power ``P = A + B log10(T)`` dB re 1 (m/s^2)^2/Hz on
  period bands, converted to displacement ASD ``sqrt(10^(P/10)) / w^2``;
* a measured LIGO HAM4 ground spectrum (bundled; see ``data/ground/README.md``);
* any CSV with columns ``freq_hz,asd`` (m/sqrt(Hz)).

Each translational ground DOF of the stack gets the same ASD, incoherent with the
others. A sensor's ASD is ``sqrt(sum_j |T_j|^2 ASD^2)``; the isotropic worst case is
``sigma_max`` of the ground block times the ASD (the 40 m report's Fig. 9 bound); an
optional pendulum (a test mass hung from a body, length ``L``, quality factor ``Q``)
filters a sensor's motion by ``w0^2 / (w0^2 - w^2 + i w w0 / Q)``, the report's goal
of predicting test-mass motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources

import numpy as np

from ..model.errors import SsstackError
from ..model.stack import GroundMotion, Stack
from .solve import frequency_response

# (period s, A, B) — Peterson (1993), Tables 3 and 4; each row holds up to the next period
_NLNM = [(0.10, -162.36, 5.64), (0.17, -166.70, 0.00), (0.40, -170.00, -8.30), (0.80, -166.40, 28.90),
         (1.24, -168.60, 52.48), (2.40, -159.98, 29.81), (4.30, -141.10, 0.00), (5.00, -71.36, -99.77),
         (6.00, -97.26, -66.49), (10.00, -132.18, -31.57), (12.00, -205.27, 36.16),
         (15.60, -37.65, -104.33), (21.90, -114.37, -47.10), (31.60, -160.58, -16.28),
         (45.00, -187.50, 0.00), (70.00, -216.47, 15.70), (101.00, -185.00, 0.00),
         (154.00, -168.34, -7.61), (328.00, -217.43, 11.90), (600.00, -258.28, 26.60),
         (10000.00, -346.88, 48.75), (100000.00, None, None)]
_NHNM = [(0.10, -108.73, -17.23), (0.22, -150.34, -80.50), (0.32, -122.31, -23.87), (0.80, -116.85, 32.51),
         (3.80, -108.48, 18.08), (4.60, -74.66, -32.95), (6.30, 0.66, -127.18), (7.90, -93.37, -22.42),
         (15.40, 73.54, -162.98), (20.00, -151.52, 10.01), (354.80, -206.66, 31.63),
         (100000.00, None, None)]


def peterson_acceleration_db(period_s, model: str = "nlnm") -> np.ndarray:
    """Acceleration power (dB re 1 (m/s^2)^2/Hz) of NLNM or NHNM; NaN outside 0.1-1e5 s."""
    table = {"nlnm": _NLNM, "nhnm": _NHNM}[model]
    T = np.atleast_1d(np.asarray(period_s, float))
    out = np.full(T.shape, np.nan)
    for (t0, A, B), (t1, _, _) in zip(table[:-1], table[1:]):
        sel = (T >= t0) & (T < t1) if t1 < table[-1][0] else (T >= t0) & (T <= t1)
        out[sel] = A + B * np.log10(T[sel])
    return out


def peterson_displacement_asd(f_hz, model: str = "nlnm") -> np.ndarray:
    """Displacement ASD (m/sqrt(Hz)) of NLNM or NHNM at ``f_hz`` (1e-5 to 10 Hz)."""
    f = np.asarray(f_hz, float)
    p = peterson_acceleration_db(1.0 / f, model)
    return np.sqrt(10 ** (p / 10)) / (2 * np.pi * f) ** 2


def ligo_ham4(f_hz=None):
    """The bundled LIGO HAM4 ground displacement ASD; interpolated (log-log) at ``f_hz``."""
    with resources.files("ssstack").joinpath("data/ground/ligo-ham4-ground-asd.npz").open("rb") as fh:
        with np.load(fh, allow_pickle=False) as z:
            f, asd = np.array(z["f"]), np.array(z["asd"])
    if f_hz is None:
        return f, asd
    return f_hz, _loglog(f, asd, f_hz)


def _loglog(f, asd, at):
    at = np.asarray(at, float)
    out = np.exp(np.interp(np.log(at), np.log(f), np.log(asd), left=np.nan, right=np.nan))
    return out


def read_asd_csv(path):
    """A ground ASD from CSV with columns ``freq_hz,asd`` (m/sqrt(Hz))."""
    from ..io.atomic import read_csv_rows

    _, rows = read_csv_rows(path, ("freq_hz", "asd"))
    if not rows:
        raise SsstackError(f"{path}: no data rows (expected freq_hz,asd)")
    try:
        f = np.array([float(r["freq_hz"]) for _, r in rows])
        a = np.array([float(r["asd"]) for _, r in rows])
    except ValueError:
        raise SsstackError(f"{path}: freq_hz and asd must be numbers") from None
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(a)) and np.all(f > 0) and np.all(a > 0)):
        raise SsstackError(f"{path}: freq_hz and asd must be finite and positive")
    if np.any(np.diff(f) <= 0):
        raise SsstackError(f"{path}: freq_hz must be strictly increasing")
    return f, a


def ground_asd(spec: str, f_hz) -> np.ndarray:
    """``"nlnm"``, ``"nhnm"``, ``"ligo-ham4"`` or a CSV path, at ``f_hz``."""
    if spec in ("nlnm", "nhnm"):
        return peterson_displacement_asd(f_hz, spec)
    if spec == "ligo-ham4":
        return ligo_ham4(f_hz)[1]
    f, a = read_asd_csv(spec)
    return _loglog(f, a, f_hz)


def pendulum(f_hz, length: float, q: float = 1e3) -> np.ndarray:
    """Suspension-point to test-mass transfer of a simple pendulum."""
    if not (isinstance(length, (int, float)) and math.isfinite(length) and length > 0):
        raise SsstackError(f"pendulum length must be a positive finite length in m, got {length!r}")
    w0 = math.sqrt(9.80665 / length)
    w = 2 * np.pi * np.asarray(f_hz, float)
    return w0 ** 2 / (w0 ** 2 - w ** 2 + 1j * w * w0 / q)


@dataclass(frozen=True, eq=False)
class NoiseBudget:
    """Sensor ASDs under ground motion.

    Attributes
    ----------
    freq_hz, ground : arrays
        Frequencies and the ground displacement ASD used for every ground DOF.
    sensors : tuple of str
    asd : (nf, n_sensors) array
        Total ASD of each sensor (its units / sqrt(Hz)).
    contributions : (nf, n_sensors, n_ground) array
        Each ground DOF's part.
    worst_case : (nf,) array
        sigma_max of the ground block for the translational outputs, times the ASD.
    ground_dofs : tuple of str
    """

    freq_hz: np.ndarray
    ground: np.ndarray
    sensors: tuple
    asd: np.ndarray
    contributions: np.ndarray
    worst_case: np.ndarray
    ground_dofs: tuple

    def rms(self, sensor: str, fmin: float | None = None) -> float:
        """RMS of a sensor over the budget's band (above ``fmin``)."""
        i = self.sensors.index(sensor)
        f = self.freq_hz
        sel = f >= (fmin or 0)
        return float(np.sqrt(np.trapezoid(self.asd[sel, i] ** 2, f[sel])))


def noise_budget(stack: Stack, f_hz, ground="nlnm", *, pendulum_on: str | None = None,
                 pendulum_length: float = 1.0, pendulum_q: float = 1e3) -> NoiseBudget:
    """Budget of every sensor under translational ground motion of ASD ``ground``
    (a spec for :func:`ground_asd` or an array on ``f_hz``). With ``pendulum_on`` (a
    sensor name), a sensor ``<name>:test_mass`` is added: that sensor's motion
    filtered by a pendulum."""
    f = np.asarray(f_hz, float)
    dofs = [e.name for e in stack.excitations if isinstance(e, GroundMotion) and e.dof in ("x", "y", "z")]
    if not dofs:
        raise SsstackError(f"stack '{stack.name}': no translational ground excitation (x_g, y_g or z_g)")
    g = ground_asd(ground, f) if isinstance(ground, str) else np.asarray(ground, float)
    if np.any(~np.isfinite(g)):
        raise SsstackError(f"the ground spectrum does not cover {f.min():g}-{f.max():g} Hz")
    frf = frequency_response(stack, f)
    cols = [frf.inputs.index(d) for d in dofs]
    T = frf.values[:, :, cols]                                    # (nf, ns, ng)
    names = list(frf.outputs)
    if pendulum_on is not None:
        if pendulum_on not in names:
            raise SsstackError(f"no sensor '{pendulum_on}' to hang the pendulum from")
        P = pendulum(f, pendulum_length, pendulum_q)
        T = np.concatenate([T, (P[:, None] * T[:, names.index(pendulum_on), :])[:, None, :]], axis=1)
        names.append(f"{pendulum_on}:test_mass")
    contrib = np.abs(T) * g[:, None, None]
    asd = np.sqrt(np.sum(contrib ** 2, axis=2))
    worst = np.linalg.svd(T, compute_uv=False)[:, 0] * g
    return NoiseBudget(f, g, tuple(names), asd, contrib, worst, tuple(dofs))
