"""``SeedTrackingEnvs``: the training environments of a seed batch, one per seed, stepped as one batch.

The seed-batched learner (:mod:`gptd3.rl.batched`) trains S seeds of one recipe in lockstep, each in its own
:class:`~gptd3.envs.tracking.TrackingEnv` (its own generator, robot, start, leader path and GP posterior draw
per episode). Stepping them one by one costs S dynamics calls, S rewards and S observations per control step,
about as much as the batched TD3 update itself. This class keeps the S environments for what happens once per
episode (:meth:`reset`: every draw from each environment's generator, exactly as alone) and does each control
step for all of them in one pass: one posterior-sample evaluation for every seed's row
(:class:`~gptd3.models.predictor.SampleRows`), one integration, one reward and one observation. Every quantity
is computed with the operations ``TrackingEnv.step`` applies to its one row (element-wise, or reductions along a
row), so each seed's transitions equal its environment's own, to the bit (tests/test_seed_batch.py).

It runs the training backends that draw nothing while stepping: the GP mean, the GP posterior and randomised
variants, and the nominal model, with or without the residual on Kanayama (:func:`supported` says which);
others step their environments one by one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gptd3.envs.dynamics import GPDynamics, NominalDynamics, TrainingGPDynamics, hold_twist
from gptd3.envs.rewards import dual_layer_reward_batch
from gptd3.envs.tracking import ErrorTracker, ResidualTrackingEnv, TrackingEnv, period
from gptd3.models.predictor import SampleRows
from gptd3.robot.kinematics import integrate_substeps, mix, to_robot_frame, wheels_to_twist, wrap_angle


def supported(envs: Sequence[object]) -> bool:
    """Whether :class:`SeedTrackingEnvs` can step ``envs`` as one batch: tracking environments of one class, not
    recording, on a GP or nominal backend of one kind."""
    if not envs or not all(type(e) is type(envs[0]) and isinstance(e, TrackingEnv) for e in envs):
        return False
    kinds = {type(e.dyn) for e in envs}
    return (
        len(kinds) == 1
        and kinds.pop() in (GPDynamics, TrainingGPDynamics, NominalDynamics)
        and not any(e.record for e in envs)
    )


class SeedTrackingEnvs:
    """S tracking environments of one recipe stepped as one batch (module docstring).

    Args:
        envs: One environment per seed (:func:`supported`).
    """

    def __init__(self, envs: Sequence[TrackingEnv]) -> None:
        if not supported(envs):
            raise ValueError(
                "SeedTrackingEnvs: expected non-recording tracking environments on one GP or nominal backend"
            )
        self.envs = list(envs)
        self.S = len(self.envs)
        e = self.envs[0]
        self.n_sub, self.dt, self.max_k = e.n_sub, e.dt, e.max_k
        self.action_range, self.limit, self.reward_cfg = e.action_range, e.limit, e.reward_cfg
        self.residual = e.residual if isinstance(e, ResidualTrackingEnv) else None
        self.tracker = ErrorTracker(e.task.observation, batch=self.S)
        self.obs: np.ndarray | None = None

    # ------------------------------------------------------------------ episodes
    def reset(self, seeds: Sequence[int | None] | None = None) -> np.ndarray:
        """Start every environment's next episode (``seeds``: each environment's ``reset(seed=...)``, None to go
        on with its generator) and gather the episodes' state; the ``(S, 6)`` observations."""
        seeds = [None] * self.S if seeds is None else list(seeds)
        out = [env.reset(seed=s) for env, s in zip(self.envs, seeds, strict=True)]
        envs = self.envs
        self.k = 0
        self.pose = np.stack([env.pose for env in envs])
        self.idx = np.concatenate([env._idx for env in envs])  # each seed's robot (dynamics names)
        self._e_true = np.stack([env._e_true for env in envs])
        tgt = [env.target for env in envs]
        self.target_pos = np.stack([t.pos for t in tgt])  # (S, K + 1, 2)
        self.heading = np.stack([t.heading for t in tgt])
        self.speed = np.stack([t.speed for t in tgt])
        self.omega = np.stack([t.omega for t in tgt])
        self.leader_heading = np.stack([t.leader_heading for t in tgt])
        self.arc = np.stack([env._target_arc for env in envs])
        self.tracker.prev = np.concatenate([env.tracker.prev for env in envs])
        self.tracker.sums = np.concatenate([env.tracker.sums for env in envs])
        self._twist = np.zeros((self.S, 2))
        self._gather_dynamics()
        self.info = self._batch_info([info for _, info in out])
        self.obs = np.stack([obs for obs, _ in out])
        return self.obs

    def _gather_dynamics(self) -> None:
        dyn = [env.dyn for env in self.envs]
        d0 = dyn[0]
        self.kind = type(d0)
        if self.kind is NominalDynamics:
            return
        self.p = d0.predictor
        self.ridx = np.concatenate([d._map[env._idx] for d, env in zip(dyn, self.envs, strict=True)])
        self.twist_input = d0.twist_input
        self.prev = np.concatenate([d._prev for d in dyn])  # (S, 2) at rest
        if self.kind is TrainingGPDynamics:
            self.gain = np.concatenate([d.gain[env._idx] for d, env in zip(dyn, self.envs, strict=True)])
            self.delay = np.array([min(d.delay, self.n_sub) for d in dyn])
            self.rows = SampleRows([d.sample for d in dyn], self.ridx)

    def _batch_info(self, infos: list[dict]) -> dict:
        """The entries the residual's base law reads, one array per key (as ``stack_infos`` gives them)."""
        keys = ("ref_e_x", "ref_e_y", "ref_e_theta", "ref_v", "ref_omega")
        return {k: np.array([i[k] for i in infos], dtype=float) for k in keys}

    # ------------------------------------------------------------------ stepping
    def _rollout(self, prev_pose: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(S, n_sub, 3)`` poses and the ``(S, 2)`` measured twists of one control step of every seed."""
        n, dt = self.n_sub, self.dt
        if self.kind is NominalDynamics:
            robot = self.envs[0].dyn.robot
            w = np.clip(u, -robot.wheel_limit_rad_s, robot.wheel_limit_rad_s)
            v, om = wheels_to_twist(w[:, 0], w[:, 1], robot)
            poses = integrate_substeps(prev_pose, np.repeat(v[:, None], n, 1), np.repeat(om[:, None], n, 1), dt)
            return poses, hold_twist(period(prev_pose, poses), dt)
        if self.kind is GPDynamics:
            q = np.concatenate([u, self.prev], axis=1) if self.twist_input else u
            vw = self.p.mean(q, self.ridx)
            self.prev = vw
            v, om = np.repeat(vw[:, None, 0], n, 1), np.repeat(vw[:, None, 1], n, 1)
            return integrate_substeps(prev_pose, v, om, dt), vw
        g = u * self.gain
        q = np.concatenate([g, self.prev], axis=1) if self.twist_input else g
        vw = self.rows.mean(q)
        held = np.arange(n)[None, :] < self.delay[:, None]  # the previous twist for the first `delay` steps
        v = np.where(held, self.prev[:, None, 0], vw[:, None, 0])
        om = np.where(held, self.prev[:, None, 1], vw[:, None, 1])
        self.prev = vw
        poses = integrate_substeps(prev_pose, v, om, dt)
        twist = np.where((self.delay == 0)[:, None], vw, hold_twist(period(prev_pose, poses), dt))
        return poses, twist

    def step(self, action: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool, np.ndarray | None]:
        """``(S, 2)`` actions in [-1, 1] -> the next observations (the new episodes' first where the episodes
        ended), ``(S,)`` rewards, whether the episodes ended (every seed's ends at the same step) and then the
        ``(S, 6)`` observations they ended on (time-outs: not terminal), else None."""
        action = np.asarray(action, dtype=float).reshape(self.S, 2)
        if self.residual is not None:
            action = self.residual.compose_batch(self.info, action)
        a = np.clip(action, -1.0, 1.0) * self.action_range
        u = mix(a[:, 0], a[:, 1], self.limit)
        k0, prev_pose, e_prev = self.k, self.pose, self._e_true
        poses, self._twist = self._rollout(prev_pose, u)
        self.pose = poses[:, -1]
        self.k = k1 = k0 + self.n_sub
        rows = np.arange(self.S)
        e_now = self._e_true = to_robot_frame(self.pose, self.target_pos[:, k1])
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
                "dp_target": self.arc[rows, k1] - self.arc[rows, k0],
                "theta": wrap_angle(self.leader_heading[:, k1] - self.pose[:, 2]),
                "u_norm": np.hypot(u[:, 0], u[:, 1]),
            },
            self.reward_cfg,
        )
        measured = self.pose  # the GP and nominal backends measure the true pose
        tgt = self.target_pos[:, k1]
        raw = self.tracker.update(measured, tgt)
        obs = self.tracker.normalise(raw)
        e_ref = to_robot_frame(measured, tgt)
        self.info = {
            "ref_e_x": e_ref[:, 0],
            "ref_e_y": e_ref[:, 1],
            "ref_e_theta": wrap_angle(self.heading[:, k1] - measured[:, 2]),
            "ref_v": self.speed[:, k1],
            "ref_omega": self.omega[:, k1],
        }
        if self.k >= self.max_k:
            return self.reset(), reward, True, obs
        self.obs = obs
        return obs, reward, False, None
