"""GP-MPPI: sampling-based model-predictive control that plans on the fitted GP of the robot it drives.

At every control step (5 Hz, as TD3_1) :class:`GPMPPI` samples ``samples`` sequences of ``horizon_steps``
actions around its previous plan (as corrections of the reference's feedforward action, the wheel speeds
that would drive the target's own speed and turn rate: MPPI's control cost then pulls towards following
the reference rather than towards standing still), rolls each through the GP posterior mean of the robot (the same
``(u_x, u_y)`` channels, +-``stage1.action_range``, the same mixing to wheel commands and the same wheel
limit as the environment), scores them and applies the first action of the cost-weighted mean
(Williams et al. 2017, model predictive path integral control; ``pytorch-mppi`` does the sampling and
weighting).

Its state is the robot and the target in the frame of the robot's *measured* pose at decision time:
``(x, y, theta)`` of the robot (zero at the start of the plan) and of the target, which is extrapolated with
the reference's current speed and turn rate, as Kanayama's law uses them. The running cost of a step is
the squared distance to the target after it in units of ``position_scale_m``, plus, optionally, the GP's
posterior variance of the predicted (v, omega) (``variance_weight``: prefer commands where the model is
sure).
"""

from __future__ import annotations

import numpy as np
import torch
from pytorch_mppi import MPPI

from gptd3.config import Config, MPPIConfig
from gptd3.gp import FastGPPredictor
from gptd3.kinematics import integrate_arc, mix


class GPMPPI:
    """The ``mppi`` controller family (one deterministic run: its sampling noise is re-seeded with
    ``baselines.mppi.seed`` at every episode, without touching torch's global generator).

    Args:
        cfg: The configuration (``baselines.mppi``, the robot, the action range and the control period).
        predictor: The fitted GPs; the controller plans on the one of ``info["robot"]``.
    """

    name = "mppi"

    def __init__(self, cfg: Config, predictor: FastGPPredictor) -> None:
        self.p: MPPIConfig = cfg.baselines.mppi
        self.predictor = predictor
        self.robot = cfg.robot
        self.limit = cfg.robot.wheel_limit_rad_s
        self.action_range = cfg.stage1.action_range
        self.dt = cfg.scenario.dt_s * cfg.scenario.control_every
        self.seed = self.p.seed
        self._ref = (0.0, 0.0)
        self._ff = np.zeros(2)
        self._idx = np.zeros(self.p.samples, dtype=int)
        sigma = torch.eye(2, dtype=torch.float64) * self.p.noise_std_rad_s**2
        bound = torch.full((2,), 2 * self.action_range, dtype=torch.float64)  # corrections; totals are clipped
        self.mppi = MPPI(
            self._dynamics,
            self._cost,
            nx=6,
            noise_sigma=sigma,
            num_samples=self.p.samples,
            horizon=self.p.horizon_steps,
            lambda_=self.p.temperature,
            u_min=-bound,
            u_max=bound,
        )
        self.reset()

    def reset(self) -> None:
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            self.mppi.reset()
            self._rng = torch.random.get_rng_state()

    def _total(self, a: np.ndarray) -> np.ndarray:
        """Planned corrections ``(K, 2)`` -> actions (u_x, u_y): the feedforward plus the correction, clipped."""
        return np.clip(self._ff + a, -self.action_range, self.action_range)

    def _twist(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GP posterior mean (and variance) of (v, omega) for corrections ``a`` ``(K, 2)`` in rad/s."""
        u = self._total(a)
        wheels = mix(u[:, 0], u[:, 1], self.limit)
        if self.p.variance_weight > 0:
            mean, var = self.predictor.mean_var(wheels[None], self._idx[:1])
            return mean[0], var[0]
        return self.predictor.mean(wheels, self._idx[: len(u)]), None

    def _dynamics(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        s = state.numpy()
        vw, var = self._twist(action.numpy())
        self._var = var
        out = np.empty_like(s)
        out[:, 0:3] = integrate_arc(s[:, 0:3], vw[:, 0], vw[:, 1], self.dt)
        v_r, w_r = self._ref
        out[:, 3:6] = integrate_arc(s[:, 3:6], v_r, w_r, self.dt)
        return torch.from_numpy(out)

    def _cost(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        s = state.numpy()
        cost = ((s[:, 0] - s[:, 3]) ** 2 + (s[:, 1] - s[:, 4]) ** 2) / self.p.position_scale_m**2
        if self._var is not None:
            cost = cost + self.p.variance_weight * self._var.sum(axis=1)
        return torch.from_numpy(cost)

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self._idx[:] = self.predictor.index([info["robot"]])[0]
        self._ref = (info["ref_v"], info["ref_omega"])
        r, half_axle = self.robot.wheel_radius_m, self.robot.axle_length_m / 2
        self._ff = np.array([info["ref_v"] / r, info["ref_omega"] * half_axle / r])
        target = [info["ref_e_x"], info["ref_e_y"], info["ref_e_theta"]]
        state = torch.tensor([0.0, 0.0, 0.0, *target], dtype=torch.float64)
        with torch.random.fork_rng(devices=[]):
            torch.random.set_rng_state(self._rng)
            a = self.mppi.command(state).numpy()
            self._rng = torch.random.get_rng_state()
        return self._total(a[None])[0] / self.action_range
