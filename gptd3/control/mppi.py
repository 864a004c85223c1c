"""GP-MPPI: sampling-based model-predictive control that plans on the fitted GP of the robot it drives.

At every control step (5 Hz, as TD3_1) :class:`GPMPPI` samples ``samples`` sequences of ``horizon_steps``
actions around its previous plan (as corrections of the reference's feedforward action, the wheel speeds
that would drive the target's own speed and turn rate: MPPI's control cost then pulls towards following
the reference rather than towards standing still), rolls each through the GP posterior mean of the robot (the same
``(u_x, u_y)`` channels, +-``stage1.action_range``, the same mixing to wheel commands and the same wheel
limit as the environment), scores them and applies the first action of the cost-weighted mean
(Williams et al. 2017, model predictive path integral control; ``pytorch-mppi`` does the sampling and
weighting; its ``MPPI_Batched`` plans a batch of episodes run in lockstep in one dynamics call per
horizon step, every episode with the same noise sequence, so an episode plans the same alone or in a batch).

Its state is the robot and the target in the frame of the robot's *measured* pose at decision time:
``(x, y, theta)`` of the robot (zero at the start of the plan) and of the target, which is extrapolated with
the reference's current speed and turn rate, as Kanayama's law uses them. On a state-aware GP
(``gp.inputs: command_and_twist``) the state also carries the robot's twist: it starts from the twist
measured over the last control period (the step info's ``v_meas``, ``omega_meas``) and each horizon step's
predicted twist is the next step's GP input. The running cost of a step is
the squared distance to the target after it in units of ``position_scale_m``, plus, optionally, the GP's
posterior variance of the predicted (v, omega) (``variance_weight``: prefer commands where the model is
sure).
"""

from __future__ import annotations

import numpy as np
import torch
from pytorch_mppi.mppi import MPPI_Batched

from gptd3.control.laws import Batched
from gptd3.core.config import MPPIConfig, RobotConfig
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.kinematics import integrate_arc, mix


class GPMPPI(Batched):
    """The ``mppi`` controller family (one deterministic run: its sampling noise is re-seeded with
    ``baselines.mppi.seed`` at every episode, without touching torch's global generator).

    ``reset(n)`` starts ``n`` episodes in lockstep; ``act_batch`` plans all of them together. The noise
    is shared by the episodes of a batch and the initial plan is the same for each, so an episode gets
    the same actions alone as in any batch (tests/test_batch.py).

    Args:
        params: ``baselines.mppi``.
        robot: The robot geometry (wheel mixing and limit).
        action_range: ``stage1.action_range``, the (u_x, u_y) range every controller shares (rad/s).
        control_dt_s: The control period (s): ``scenario.dt_s * scenario.control_every``.
        predictor: The fitted GPs; the controller plans on the one of each episode's ``info["robot"]``.
    """

    name = "mppi"

    def __init__(
        self,
        params: MPPIConfig,
        robot: RobotConfig,
        action_range: float,
        control_dt_s: float,
        predictor: FastGPPredictor,
    ) -> None:
        self.p = params
        self.predictor = predictor
        self.robot = robot
        self.limit = robot.wheel_limit_rad_s
        self.action_range = action_range
        self.dt = control_dt_s
        self.seed = self.p.seed
        self._var = None
        self.twist_state = predictor.n_inputs > 2
        sigma = torch.eye(2, dtype=torch.float64) * self.p.noise_std_rad_s**2
        bound = torch.full((2,), 2 * self.action_range, dtype=torch.float64)  # corrections; totals are clipped
        with torch.random.fork_rng(devices=[]):
            self.mppi = MPPI_Batched(
                self._dynamics,
                self._cost,
                nx=8 if self.twist_state else 6,
                noise_sigma=sigma,
                num_envs=1,
                num_samples=self.p.samples,
                horizon=self.p.horizon_steps,
                lambda_=self.p.temperature,
                u_min=-bound,
                u_max=bound,
            )
        self.reset()

    def reset(self, n: int = 1) -> None:
        """Start ``n`` episodes: the same seeded initial plan for each."""
        m = self.mppi
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(self.seed)
            first = m._sample_noise((1, m.T))
            m.N = n
            m.U = first.expand(n, -1, -1).clone()
            self._rng = torch.random.get_rng_state()
        self.n = n

    def _total(self, a: np.ndarray) -> np.ndarray:
        """Planned corrections ``(N K, 2)`` -> actions (u_x, u_y): each episode's feedforward plus the
        correction, clipped."""
        return np.clip(self._ff_rows + a, -self.action_range, self.action_range)

    def _twist(self, a: np.ndarray, prev: np.ndarray | None) -> tuple[np.ndarray, np.ndarray | None]:
        """GP posterior mean (and variance) of (v, omega) for corrections ``a`` ``(N K, 2)`` in rad/s (and, on
        a state-aware GP, the previous twists ``prev`` ``(N K, 2)``)."""
        u = self._total(a)
        wheels = mix(u[:, 0], u[:, 1], self.limit)
        if prev is not None:
            wheels = np.concatenate([wheels, prev], axis=1)
        if self.p.variance_weight > 0:
            k = self.p.samples
            mean, var = self.predictor.mean_var(wheels.reshape(self.n, k, -1), self._idx)
            return mean.reshape(-1, 2), var.reshape(-1, 2)
        k = self.p.samples
        mean = [self.predictor.planning_mean(wheels[i * k : (i + 1) * k], int(r)) for i, r in enumerate(self._idx)]
        return np.concatenate(mean), None

    def _dynamics(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        s = state.numpy()
        vw, var = self._twist(action.numpy(), s[:, 6:8] if self.twist_state else None)
        self._var = var
        out = np.empty_like(s)
        out[:, 0:3] = integrate_arc(s[:, 0:3], vw[:, 0], vw[:, 1], self.dt)
        out[:, 3:6] = integrate_arc(s[:, 3:6], self._ref_rows[:, 0], self._ref_rows[:, 1], self.dt)
        if self.twist_state:
            out[:, 6:8] = vw
        return torch.from_numpy(out)

    def _cost(self, state: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        s = state.numpy()
        cost = ((s[:, 0] - s[:, 3]) ** 2 + (s[:, 1] - s[:, 4]) ** 2) / self.p.position_scale_m**2
        if self._var is not None:
            cost = cost + self.p.variance_weight * self._var.sum(axis=1)
        return torch.from_numpy(cost)

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        if len(info["robot"]) != self.n:
            raise ValueError(f"GPMPPI: reset for {self.n} episodes, got a batch of {len(info['robot'])}")
        k = self.p.samples
        self._idx = self.predictor.index(info["robot"])
        ref = np.stack([info["ref_v"], info["ref_omega"]], axis=-1)  # (N, 2)
        self._ref_rows = np.repeat(ref, k, axis=0)
        r, half_axle = self.robot.wheel_radius_m, self.robot.axle_length_m / 2
        ff = np.stack([info["ref_v"] / r, info["ref_omega"] * half_axle / r], axis=-1)  # (N, 2)
        self._ff_rows = np.repeat(ff, k, axis=0)
        target = np.stack([info["ref_e_x"], info["ref_e_y"], info["ref_e_theta"]], axis=-1)
        parts = [np.zeros((self.n, 3)), target]
        if self.twist_state:
            parts.append(np.stack([info["v_meas"], info["omega_meas"]], axis=-1))
        state = torch.from_numpy(np.concatenate(parts, axis=1))
        with torch.random.fork_rng(devices=[]):
            torch.random.set_rng_state(self._rng)
            a = self.mppi.command(state).numpy()  # (N, 2)
            self._rng = torch.random.get_rng_state()
        return np.clip(ff + a, -self.action_range, self.action_range) / self.action_range
