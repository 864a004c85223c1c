"""Dynamics backends an environment can run on, behind one interface.

* ``gp``: the fitted GP posterior mean, the paper's noise-free virtual environment.
* ``plant``: the true plant, with relative noise on the realised v, omega at every physics step (slip)
  and pose-measurement noise on what the controller observes.
* ``nominal``: ideal kinematics (commanded = realised wheel speed), the "no model learning" ablation.

A backend maps wheel commands held for ``n_sub`` physics steps to the true poses after each step, and a
true pose to what the controller measures.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

from gptd3.config import Config
from gptd3.gp import FastGPPredictor
from gptd3.kinematics import integrate_substeps, wheels_to_twist
from gptd3.plant import TruePlant

BACKENDS = ("gp", "plant", "nominal")


class Dynamics(Protocol):
    """What an environment needs from a backend; ``idx`` indexes ``names``."""

    names: tuple[str, ...]

    def rollout(self, pose: np.ndarray, u: np.ndarray, idx: np.ndarray, n_sub: int, dt: float, rng) -> np.ndarray:
        """``(B, 3)`` poses, ``(B, 2)`` wheel commands -> ``(B, n_sub, 3)`` true poses."""
        ...

    def observe(self, pose: np.ndarray, rng) -> np.ndarray:
        """True poses -> measured poses (same shape)."""
        ...


def _hold(pose: np.ndarray, v: np.ndarray, om: np.ndarray, n_sub: int, dt: float) -> np.ndarray:
    v = np.repeat(np.asarray(v)[:, None], n_sub, axis=1)
    om = np.repeat(np.asarray(om)[:, None], n_sub, axis=1)
    return integrate_substeps(pose, v, om, dt)


class GPDynamics:
    """The GP virtual environment: noise-free posterior means of (v, omega)."""

    def __init__(self, predictor: FastGPPredictor, names: Sequence[str] | None = None) -> None:
        self.predictor = predictor
        self.names = tuple(names or predictor.names)
        self._map = predictor.index(self.names)

    def rollout(self, pose, u, idx, n_sub, dt, rng=None):
        vw = self.predictor.mean(u, self._map[idx])
        return _hold(pose, vw[:, 0], vw[:, 1], n_sub, dt)

    def observe(self, pose, rng=None):
        return pose


class PlantDynamics:
    """The true plant with its sensor noise (see :class:`~gptd3.plant.TruePlant`)."""

    def __init__(self, plant: TruePlant) -> None:
        self.plant = plant
        self.names = plant.names

    def rollout(self, pose, u, idx, n_sub, dt, rng):
        return self.plant.step(pose, u, n_sub, dt, rng, idx)

    def observe(self, pose, rng):
        return self.plant.observe(pose, rng)


class NominalDynamics:
    """Ideal differential drive: realised wheel speed = command, clipped to the wheel limit."""

    def __init__(self, cfg: Config, names: Sequence[str]) -> None:
        self.robot = cfg.robot
        self.names = tuple(names)

    def rollout(self, pose, u, idx, n_sub, dt, rng=None):
        w = np.clip(u, -self.robot.wheel_limit_rad_s, self.robot.wheel_limit_rad_s)
        v, om = wheels_to_twist(w[:, 0], w[:, 1], self.robot)
        return _hold(pose, v, om, n_sub, dt)

    def observe(self, pose, rng=None):
        return pose


def make_dynamics(
    backend: str, cfg: Config, names: Sequence[str], predictor: FastGPPredictor | None = None, **plant_kw
) -> Dynamics:
    """Build a backend by name for robots ``names`` (``plant_kw`` go to :class:`~gptd3.plant.TruePlant`)."""
    if backend == "gp":
        if predictor is None:
            raise ValueError("backend 'gp' needs the fitted GP predictor (models/gp/gp_models.pt)")
        return GPDynamics(predictor, names)
    if backend == "plant":
        return PlantDynamics(TruePlant(cfg, names, **plant_kw))
    if backend == "nominal":
        return NominalDynamics(cfg, names)
    raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
