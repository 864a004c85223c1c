"""``BatchTrackingEnv``: B stage-1 episodes in lockstep on a deterministic backend, one array per quantity.

What :class:`~gptd3.envs.tracking.TrackingEnv` does for one episode, this does for B episodes of one
robot, one leader path and B start poses on a backend without noise or state (``gp``, ``nominal``):
one dynamics call, one error update and one reward computation per control step for the whole batch.
Each quantity is computed with the same operations as in ``TrackingEnv`` (element-wise, or reductions
along a row), so every episode's trace equals the one ``TrackingEnv`` gives it alone, to the bit
(tests/test_batch.py). Evaluation uses it for the generalisation grid and the stage-1 tables on the GP
models; episodes on the noisy or stateful plants run one ``TrackingEnv`` each, in lockstep
(:func:`gptd3.evaluation.tracking_rollouts.rollout_batch`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gptd3.envs.dynamics import Dynamics
from gptd3.envs.rewards import dual_layer_reward_batch
from gptd3.envs.tracking import ErrorTracker, Trace, TrackingTask, period
from gptd3.robot.kinematics import mix, to_robot_frame, wrap_angle
from gptd3.robot.scenario import stage1_target

DETERMINISTIC = ("gp", "nominal")
"""Backends a :class:`BatchTrackingEnv` runs on (no noise, no state between control steps)."""


class BatchTrackingEnv:
    """B episodes of one robot tracking one path from B start poses.

    Args:
        task: What a tracking environment reads of the configuration.
        dynamics: A stateless, noise-free backend holding ``robot``.
        robot: The robot of every episode.
        starts: ``(B, 3)`` start poses.
        path: Leader path name (default ``scenario.path``).
    """

    def __init__(
        self,
        task: TrackingTask,
        dynamics: Dynamics,
        robot: str,
        starts: Sequence[Sequence[float]],
        path: str | None = None,
    ) -> None:
        if dynamics.stateful:
            raise ValueError("BatchTrackingEnv: the backend must be stateless (run stateful plants per episode)")
        self.task = task
        self.dyn = dynamics
        self.robot = robot
        self.starts = np.asarray(starts, dtype=float).reshape(-1, 3)
        self.n = len(self.starts)
        self.idx = np.full(self.n, dynamics.names.index(robot))
        self.target = stage1_target(task.scenario, path)
        seg = np.linalg.norm(np.diff(self.target.pos, axis=0), axis=1)
        self._target_arc = np.concatenate([[0.0], np.cumsum(seg)])
        sc = task.scenario
        self.n_sub, self.dt, self.max_k = sc.control_every, sc.dt_s, sc.episode_steps
        self.action_range = task.action_range
        self.limit = task.wheel_limit_rad_s
        self.reward_cfg = task.reward
        self.tracker = ErrorTracker(task.observation, batch=self.n)

    def _at(self, k: int) -> np.ndarray:
        return np.broadcast_to(self.target.pos[k], (self.n, 2))

    def _observe(self) -> tuple[np.ndarray, dict]:
        measured = self.dyn.observe(self.pose, None)
        k = self.k
        raw = self.tracker.update(measured, self._at(k))
        e_ref = to_robot_frame(measured, self._at(k))
        info = {
            "ref_e_x": e_ref[:, 0],
            "ref_e_y": e_ref[:, 1],
            "ref_e_theta": wrap_angle(self.target.heading[k] - measured[:, 2]),
            "ref_v": np.full(self.n, self.target.speed[k]),
            "ref_omega": np.full(self.n, self.target.omega[k]),
            "raw_obs": raw,
            "robot": (self.robot,) * self.n,
            "v_meas": self._twist[:, 0],
            "omega_meas": self._twist[:, 1],
        }
        return self.tracker.normalise(raw), info

    def reset(self) -> tuple[np.ndarray, dict]:
        """Put every episode at its start; the batch observation ``(B, 6)`` and batch info."""
        self.pose = self.starts.copy()
        self.k = 0
        self._twist = np.zeros((self.n, 2))
        self.dyn.reset(self.pose, self.idx)
        self._e_true = to_robot_frame(self.pose, self._at(0))
        self.tracker.reset()
        self._poses = [self.pose[:, None].copy()]
        self._rewards: list[np.ndarray] = []
        return self._observe()

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, dict]:
        """``(B, 2)`` normalised actions -> observation, ``(B,)`` rewards, whether the episodes ended, info."""
        a = np.clip(np.asarray(action, dtype=float).reshape(self.n, 2), -1.0, 1.0) * self.action_range
        u = mix(a[:, 0], a[:, 1], self.limit)
        k0, prev_pose, e_prev = self.k, self.pose, self._e_true
        poses = self.dyn.rollout(prev_pose, u, self.idx, self.n_sub, self.dt, None)  # (B, n_sub, 3)
        self.pose = poses[:, -1]
        self._twist = self.dyn.measure_twist(period(prev_pose, poses), self.dt, None)
        self.k = k1 = k0 + self.n_sub
        e_now = self._e_true = to_robot_frame(self.pose, self._at(k1))
        path_xy = np.concatenate([prev_pose[:, None, :2], poses[:, :, :2]], axis=1)
        reward = dual_layer_reward_batch(
            {
                "e_d_prev": np.hypot(e_prev[:, 0], e_prev[:, 1]),
                "e_d": np.hypot(e_now[:, 0], e_now[:, 1]),
                "e_x_prev": e_prev[:, 0],
                "e_y_prev": e_prev[:, 1],
                "e_x": e_now[:, 0],
                "e_y": e_now[:, 1],
                "dp_follower": np.sum(np.linalg.norm(np.diff(path_xy, axis=1), axis=2), axis=1),
                "dp_target": np.full(self.n, self._target_arc[k1] - self._target_arc[k0]),
                "theta": wrap_angle(self.target.leader_heading[k1] - self.pose[:, 2]),
                "u_norm": np.hypot(u[:, 0], u[:, 1]),
            },
            self.reward_cfg,
        )
        self._poses.append(poses)
        self._rewards.append(reward)
        obs, info = self._observe()
        return obs, reward, self.k >= self.max_k, info

    def traces(self) -> list[Trace]:
        """Each episode's :class:`~gptd3.envs.tracking.Trace` (what ``TrackingEnv`` records)."""
        return [
            Trace(
                pose=[p[b] for p in self._poses],
                target=self.target.pos,
                reward=[float(r[b]) for r in self._rewards],
            )
            for b in range(self.n)
        ]
