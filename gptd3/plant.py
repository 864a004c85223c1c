"""The "true" robot plant: Khepera I geometry plus hidden, per-robot actuator effects.

This module, and the data-synthesis stage through it, are the only code that reads the hidden actuator
parameters (``plant.robots`` in params.yaml). Everything a controller or a learner sees goes through
:class:`TruePlant`'s methods, which return velocities and noisy measurements, never the parameters.

Actuator map per wheel (docs/method.md, "The scenario")::

    w = k * sign(u) * max(|u| - d, 0) * (1 - b * |u| / u_limit),   clipped to +-u_limit

with gain k (wear, battery), dead zone d (rad/s) and sag b.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gptd3.config import Config, check_robot_name
from gptd3.kinematics import integrate_substeps, wheels_to_twist


def actuator_map(u: np.ndarray, gain: np.ndarray, dead_zone: np.ndarray, sag: np.ndarray, limit: float) -> np.ndarray:
    """Commanded -> realised wheel speed (rad/s), elementwise with broadcasting.

    Args:
        u: Commanded wheel speeds (rad/s), e.g. shape ``(R, 2)`` for ``(u_l, u_r)`` of R robots.
        gain, dead_zone, sag: Per-wheel parameters broadcastable to ``u``.
        limit: Wheel speed limit (rad/s); commands are clipped to it first, outputs too.
    """
    u = np.clip(np.asarray(u, dtype=float), -limit, limit)
    mag = np.abs(u)
    w = gain * np.sign(u) * np.maximum(mag - dead_zone, 0.0) * (1.0 - sag * mag / limit)
    return np.clip(w, -limit, limit)


class TruePlant:
    """A batch of true robots, indexed in the order of ``names``.

    Args:
        cfg: The configuration (robot geometry and the plant section).
        names: Which robots (keys of ``plant.robots``), in the batch order.
        speed_noise_frac: Override of the relative speed noise (robustness sweeps); None = params.yaml.
        gain_scale: Multiplies every wheel gain (e.g. 0.7 = 30 % actuator gain loss).
        actuators_of: Optional robot names whose actuator maps to use instead (model-mismatch tests:
            robot ``names[i]`` physically behaves like ``actuators_of[i]``).
    """

    def __init__(
        self,
        cfg: Config,
        names: Sequence[str],
        *,
        speed_noise_frac: float | None = None,
        gain_scale: float = 1.0,
        actuators_of: Sequence[str] | None = None,
    ) -> None:
        self.robot = cfg.robot
        self.names = tuple(check_robot_name(cfg, n, "robot name") for n in names)
        source = tuple(actuators_of) if actuators_of is not None else self.names
        if len(source) != len(self.names):
            raise ValueError(f"actuators_of: expected {len(self.names)} names, got {len(source)}")
        acts = [cfg.plant.robots[check_robot_name(cfg, n, "actuators_of")] for n in source]
        self._gain = gain_scale * np.array([a.gain for a in acts], dtype=float)  # (R, 2)
        self._dead_zone = np.array([a.dead_zone_rad_s for a in acts], dtype=float)
        self._sag = np.array([a.sag for a in acts], dtype=float)
        self.speed_noise_frac = cfg.plant.speed_noise_frac if speed_noise_frac is None else float(speed_noise_frac)
        self.pose_noise = np.array(
            [cfg.plant.pose_noise_xy_m, cfg.plant.pose_noise_xy_m, cfg.plant.pose_noise_theta_rad], dtype=float
        )

    def __len__(self) -> int:
        return len(self.names)

    def wheel_speeds(self, u: np.ndarray, idx: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Realised wheel speeds ``(B, 2)`` for commands ``u`` ``(B, 2)`` of robots ``idx``."""
        return actuator_map(u, self._gain[idx], self._dead_zone[idx], self._sag[idx], self.robot.wheel_limit_rad_s)

    def twist(self, u: np.ndarray, idx: np.ndarray | slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free true ``(v, omega)`` for wheel commands ``u`` of shape ``(B, 2)``."""
        w = self.wheel_speeds(u, idx)
        return wheels_to_twist(w[..., 0], w[..., 1], self.robot)

    def add_speed_noise(self, v: np.ndarray, omega: np.ndarray, rng: np.random.Generator):
        """Gaussian noise with std ``speed_noise_frac * |value|`` on each of v and omega."""
        s = self.speed_noise_frac
        return v * (1.0 + s * rng.standard_normal(np.shape(v))), omega * (
            1.0 + s * rng.standard_normal(np.shape(omega))
        )

    def step(
        self,
        pose: np.ndarray,
        u: np.ndarray,
        n_sub: int,
        dt: float,
        rng: np.random.Generator | None,
        idx: np.ndarray | slice = slice(None),
    ) -> np.ndarray:
        """Hold wheel commands for ``n_sub`` physics steps.

        Args:
            pose: ``(B, 3)`` true poses.
            u: ``(B, 2)`` wheel commands.
            n_sub: Physics steps.
            dt: Physics step (s).
            rng: Noise source; the realised v, omega get fresh relative noise at every physics step (slip).
                None = noiseless.
            idx: Which robots of the batch ``pose`` belongs to.

        Returns:
            ``(B, n_sub, 3)`` true poses after each physics step (exact arcs).
        """
        v, om = self.twist(u, idx)
        v = np.repeat(v[..., None], n_sub, axis=-1)
        om = np.repeat(om[..., None], n_sub, axis=-1)
        if rng is not None and self.speed_noise_frac > 0:
            v, om = self.add_speed_noise(v, om, rng)
        return integrate_substeps(pose, v, om, dt)

    def observe(self, pose: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """What a controller measures of a true pose: Gaussian noise of a few mm / a fraction of a degree."""
        if rng is None:
            return np.array(pose, dtype=float)
        return pose + self.pose_noise * rng.standard_normal(np.shape(pose))
