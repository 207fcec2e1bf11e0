"""The design problem on a frequency grid, fixed for all the rounds of one start: the plant's
response, the bounds, the NLP's data columns, and the closed loop of a parameter vector."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .controller import realized
from .loops import loop_responses
from .metrics import rms, smax, weighted_matrix
from .nlp import frequency_data


@dataclass(frozen=True)
class Problem:
    """A controller structure ``ctrl`` on the reduced plant's response ``P`` at grid ``f``.

    ``amp`` and ``s_max`` are the amplification and sensitivity bounds (3 % inside the
    requirements), ``limits`` the actuators' force rms limits, ``data`` the columns of
    :func:`.nlp.frequency_data`.
    """

    ctrl: object
    P: np.ndarray
    f: np.ndarray
    spec: object
    plant: object
    ol_smax: np.ndarray
    wp: np.ndarray
    amp: float
    s_max: float
    limits: np.ndarray
    data: np.ndarray

    @property
    def dims(self) -> tuple[int, int, int, int]:
        """``(nw, nu, nz, ny)``."""
        plant = self.plant
        return plant.n_w, len(plant.actuators), plant.n_z, len(plant.sensors)

    def responses(self, x) -> dict:
        """The closed-loop maps on the grid at parameters ``x`` (:func:`.loops.loop_responses`)."""
        return loop_responses(self.P, realized(self.ctrl, x).response(self.f), self.plant.n_w, self.plant.n_z)

    def gamma(self, resp: dict) -> float:
        """The weighted worst-case gain on the grid."""
        return float(smax(weighted_matrix(resp, self.wp, self.spec)).max())

    def force_ratios(self, resp: dict) -> np.ndarray:
        """Each limited actuator's force rms over its limit."""
        fin = np.isfinite(self.limits)
        return rms(self.f, resp, self.spec, self.plant)[0][fin] / self.limits[fin]

    def violation(self, resp: dict) -> float:
        """The largest requirement over its bound, squared (1: just met)."""
        inv_l = self.data[-1]
        v = max((smax(resp["S"]).max() / self.s_max) ** 2, ((smax(resp["Tzw"]) / (self.amp * self.ol_smax)).max()) ** 2,
                (smax(resp["L"][-1:])[0] * inv_l[-1]) ** 2)
        if self.spec.force_rms:
            v = max(v, (self.force_ratios(resp) ** 2).max(initial=0.0))
        return v


def problem(ctrl, P, f, spec, plant, ol_smax) -> Problem:
    """The :class:`Problem` of structure ``ctrl`` on ``P`` at grid ``f``."""
    return Problem(ctrl, P, f, spec, plant, ol_smax, spec.w_performance.at(f),
                   10 ** (spec.max_amplification_db / 20) * 0.97, 1 / spec.modulus_margin * 0.97,
                   plant.force_limits(), frequency_data(P, f, spec, plant, ol_smax))
