"""Where a design starts: the controller structure sized to the plant, and its starting points
(the structure's own, or a state space warm-started from a filter design)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .controller import ControlDesignError, Controller
from .spec import ControlSpec
from .structures import FilterController, StateSpaceController, state_space_parameters
from ..statespace.plant import ControlPlant


def filters_for(spec: ControlSpec, plant: ControlPlant, P: np.ndarray, f) -> FilterController:
    """The spec's per-loop filters, each gain scaled to its loop's median plant response."""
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


def state_space_for(spec: ControlSpec, plant: ControlPlant, P: np.ndarray, f) -> StateSpaceController:
    """The spec's state-space structure, its gain scaled to the plant's median response."""
    ny, nu = len(plant.sensors), len(plant.actuators)
    Pyu = P[:, plant.n_z:, plant.n_w:]
    g0 = float(1.0 / np.median(np.abs(Pyu)[np.abs(Pyu) > 0])) if np.any(Pyu) else 1.0
    return StateSpaceController(ny, nu, spec.controller_order, spec.complex_pairs, g0, True, 30.0 * float(f[-1]))


@dataclass(frozen=True)
class OwnStarts:
    """The structure's own start first, then random ones."""

    ctrl: object

    def __call__(self, attempt: int, rng) -> np.ndarray:
        return self.ctrl.initial(None if attempt == 0 else rng)


@dataclass(frozen=True)
class WarmStarts:
    """The filter design in modal form first, then its gains perturbed by 30 %."""

    ctrl: StateSpaceController
    x_warm: np.ndarray

    def __call__(self, attempt: int, rng) -> np.ndarray:
        if attempt == 0:
            return self.x_warm
        ctrl = self.ctrl
        x = self.x_warm.copy()
        nb = ctrl.n_real + 2 * ctrl.complex_pairs
        x[nb:] *= 1 + 0.3 * rng.normal(size=len(x) - nb)
        lo, hi = ctrl.bounds()
        return np.clip(x, lo, hi)


def warm_start(ctrl: StateSpaceController, K0: Controller, spec: ControlSpec) -> WarmStarts:
    """The state space resized to hold the filter design ``K0`` (its complex poles as pairs,
    its poles within the bounds), and the starts from ``K0`` in it."""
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
    return WarmStarts(ctrl, x_warm)
