"""``FormationEnv``: the leader on its path and four followers holding a V formation, as a PettingZoo
``ParallelEnv`` (stage 2).

Each follower has its own dynamics (its GP model on backend ``gp``, its true plant with sensor noise on
``plant``), its slot in the leader frame and its start pose (params.yaml ``formation``). The leader follows
the scenario path exactly. One ``step`` is one control step for all followers.

Per follower i (docs/method.md, "Reading the paper's formulas"):

* leader-centric error ``e_d,i = |p_i - slot_target_i|``;
* follower-centric error ``e_c,i = sum_{j != i} |(p_i - p_j) - R(theta_leader) (s_i - s_j)|`` (world frame);
* reward ``k_d2 (e_d(k-1) - e_d(k)) + k_c (e_c(k-1) - e_c(k))`` (paper eq. 21), no zero-error termination.

Observation per follower (12 numbers): the six TD3_1 inputs w.r.t. its own slot target (normalised as
in stage 1), then the other followers' positions in its own frame (3 x 2, divided by
``formation.neighbour_scale_m``). Action ``a in [-1, 1]^2`` is scaled to
``(u_x, u_y) = (stage1.action_range + stage2.action_range) * a``, so that a TD3_1 action plus a TD3_2
correction fits, then mixed and clipped as in stage 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np
from pettingzoo import ParallelEnv

from gptd3.core.config import FormationConfig, Stage2Config
from gptd3.envs.dynamics import Dynamics
from gptd3.envs.rewards import formation_reward
from gptd3.envs.tracking import ControlTask, ErrorTracker
from gptd3.robot.kinematics import mix, to_robot_frame, wrap_angle
from gptd3.robot.scenario import leader_trajectory, slot_trajectory


def consensus_error(pos: np.ndarray, slots_world: np.ndarray) -> np.ndarray:
    """Follower-centric error of each follower.

    Args:
        pos: ``(..., N, 2)`` follower positions.
        slots_world: ``(..., N, 2)`` slot offsets rotated into the world frame (``R(theta_l) s_i``).

    Returns:
        ``(..., N)``: ``sum_j |(p_i - p_j) - (s_i - s_j)|``.
    """
    dp = pos[..., :, None, :] - pos[..., None, :, :]
    ds = slots_world[..., :, None, :] - slots_world[..., None, :, :]
    return np.linalg.norm(dp - ds, axis=-1).sum(axis=-1)


@dataclass
class FormationTrace:
    """An evaluated formation episode: ``pose (K+1, N, 3)``, ``target (K+1, N, 2)``, ``reward (C, N)``."""

    pose: list = field(default_factory=list)
    reward: list = field(default_factory=list)

    def arrays(self, env: FormationEnv) -> dict[str, np.ndarray]:
        pose = np.concatenate(self.pose, axis=0)
        target = env.targets[: len(pose)]
        return {
            "pose": pose,
            "target": target,
            "leader": env.leader.pos[: len(pose)],
            "e_d": np.linalg.norm(pose[..., :2] - target, axis=-1),
            "e_c": consensus_error(pose[..., :2], env.slots_world[: len(pose)]),
            "reward": np.asarray(self.reward),
        }


class FormationEnv(ParallelEnv):
    """Leader-follower formation of ``formation.slots_m`` followers.

    Args:
        task: What a follower's control loop reads of the configuration (the scenario, the tracking
            observation, TD3_1's action range, the wheel limit).
        formation: The ``formation`` section (slots, starts, the neighbour scale).
        stage2: The ``stage2`` section (TD3_2's action range, the reward's k_d2 and k_c).
        dynamics: Backend holding every follower (names = the formation's followers, in order).
        path: Leader path name (default ``scenario.path``).
        starts: Start poses by follower (default ``formation.starts``).
        jitter: Random start perturbation ``(metres, radians)`` at every reset (training); zero for evaluation.
        record: Keep a :class:`FormationTrace` in ``self.trace``.
    """

    metadata = {"name": "gptd3_formation_v0", "render_modes": []}
    render_mode = None  # episodes go to Rerun recordings; there is no renderer

    def __init__(
        self,
        task: ControlTask,
        formation: FormationConfig,
        stage2: Stage2Config,
        dynamics: Dynamics,
        *,
        path: str | None = None,
        starts: dict[str, tuple[float, float, float]] | None = None,
        jitter: tuple[float, float] = (0.0, 0.0),
        record: bool = False,
    ) -> None:
        fm = formation
        self.task, self.formation, self.stage2 = task, formation, stage2
        self.possible_agents = list(fm.slots_m)
        self.agents: list[str] = []
        missing = [a for a in self.possible_agents if a not in dynamics.names]
        if missing:
            raise ValueError(f"followers {missing} are not in the dynamics backend ({list(dynamics.names)})")
        self.dyn = dynamics
        self._idx = np.array([dynamics.names.index(a) for a in self.possible_agents])
        self.n = len(self.possible_agents)
        sc = task.scenario
        self.leader = leader_trajectory(sc, path)
        slots = [slot_trajectory(self.leader, fm.slots_m[a], sc.dt_s) for a in self.possible_agents]
        self.slot_traj = slots
        self.targets = np.stack([s.pos for s in slots], axis=1)  # (K+1, N, 2)
        self.slots_world = self.targets - self.leader.pos[:, None, :]  # R(theta_l) s_i, (K+1, N, 2)
        self.start_poses = np.array([(starts or fm.starts)[a] for a in self.possible_agents], dtype=float)
        self.jitter = jitter
        self.record = record
        self.n_sub = sc.control_every
        self.dt = sc.dt_s
        self.max_k = sc.episode_steps
        self.action_range = task.action_range + stage2.action_range
        self.limit = task.wheel_limit_rad_s
        self.k_d2, self.k_c = stage2.k_d2, stage2.k_c
        self.tracker = ErrorTracker(task.observation, batch=self.n)
        self.nscale = fm.neighbour_scale_m
        clip = task.observation.clip
        self._obs_space = gym.spaces.Box(-clip, clip, shape=(6 + 2 * (self.n - 1),), dtype=np.float32)
        self._act_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self._others = np.array([[j for j in range(self.n) if j != i] for i in range(self.n)])
        self.rng = np.random.default_rng()
        self._rng_state_at_reset = self.rng.bit_generator.state
        self.pose = self.start_poses.copy()
        self.k = 0
        self.trace: FormationTrace | None = None

    # ------------------------------------------------------------------ PettingZoo API
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self._obs_space

    def action_space(self, agent: str) -> gym.spaces.Box:
        return self._act_space

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self._rng_state_at_reset = self.rng.bit_generator.state
        self.agents = list(self.possible_agents)
        m, rad = self.jitter
        self.pose = self.start_poses.copy()
        if m > 0 or rad > 0:
            self.pose[:, :2] += self.rng.uniform(-m, m, (self.n, 2))
            self.pose[:, 2] += self.rng.uniform(-rad, rad, self.n)
        self.k = 0
        self.dyn.reset(self.pose, self._idx, np.r_[self.leader.pos[0], self.leader.heading[0]])
        self.tracker.reset()
        self._e_d, self._e_c = self._errors()
        if self.record:
            self.trace = FormationTrace(pose=[self.pose[None].copy()])
        obs, infos = self._observe()
        return obs, infos

    def step(self, actions: dict[str, np.ndarray]):
        a = np.stack([np.clip(np.asarray(actions[ag], dtype=float).reshape(2), -1, 1) for ag in self.possible_agents])
        u = mix(a[:, 0] * self.action_range, a[:, 1] * self.action_range, self.limit)  # (N, 2)
        leader_xy = self.leader.pos[self.k + 1 : self.k + 1 + self.n_sub]  # where the leader is after each step
        poses = self.dyn.rollout(self.pose, u, self._idx, self.n_sub, self.dt, self.rng, leader_xy)  # (N, n_sub, 3)
        self.pose = poses[:, -1]
        self.k += self.n_sub
        e_d_prev, e_c_prev = self._e_d, self._e_c
        self._e_d, self._e_c = self._errors()
        r = formation_reward(e_d_prev, self._e_d, e_c_prev, self._e_c, self.k_d2, self.k_c)
        if self.trace is not None:
            self.trace.pose.append(np.swapaxes(poses, 0, 1))
            self.trace.reward.append(r)
        obs, infos = self._observe()
        for i, ag in enumerate(self.possible_agents):
            infos[ag]["u_l"], infos[ag]["u_r"] = float(u[i, 0]), float(u[i, 1])
        done = self.k >= self.max_k
        rewards = {ag: float(r[i]) for i, ag in enumerate(self.possible_agents)}
        terminations = {ag: False for ag in self.possible_agents}
        truncations = {ag: done for ag in self.possible_agents}
        if done:
            self.agents = []
        return obs, rewards, terminations, truncations, infos

    # ------------------------------------------------------------------ internals
    def _errors(self) -> tuple[np.ndarray, np.ndarray]:
        p = self.pose[:, :2]
        e_d = np.linalg.norm(p - self.targets[self.k], axis=1)
        e_c = consensus_error(p, self.slots_world[self.k])
        return e_d, e_c

    def _observe(self) -> tuple[dict, dict]:
        measured = self.dyn.observe(self.pose, self.rng)  # (N, 3)
        tgt = self.targets[self.k]
        raw = self.tracker.update(measured, tgt)  # (N, 6)
        base = self.tracker.normalise(raw)
        neigh = to_robot_frame(measured, measured[self._others][..., :2])  # (N, N-1, 2)
        obs_arr = np.concatenate([base, (neigh.reshape(self.n, -1) / self.nscale).astype(np.float32)], axis=1)
        obs_arr = np.clip(obs_arr, -self.task.observation.clip, self.task.observation.clip)
        # consensus direction for the classical law: mean of where the others say i should be, minus p_i
        sw = self.slots_world[self.k]
        want = measured[self._others][..., :2] + (sw[:, None, :] - sw[self._others])  # (N, N-1, 2)
        cons = want.mean(axis=1) - measured[:, :2]
        e_ref = raw[:, [0, 3]]  # the tracker's robot-frame errors to the slot target
        cons_ref = to_robot_frame(measured, measured[:, :2] + cons)
        obs, infos = {}, {}
        for i, ag in enumerate(self.possible_agents):
            st = self.slot_traj[i]
            obs[ag] = obs_arr[i]
            infos[ag] = {
                "k": self.k,
                "e_d": float(self._e_d[i]),
                "e_c": float(self._e_c[i]),
                "raw_obs": raw[i],
                "ref_e_x": float(e_ref[i, 0]),
                "ref_e_y": float(e_ref[i, 1]),
                "ref_e_theta": float(wrap_angle(st.heading[self.k] - measured[i, 2])),
                "ref_v": float(st.speed[self.k]),
                "ref_omega": float(st.omega[self.k]),
                "consensus_x": float(cons_ref[i, 0]),
                "consensus_y": float(cons_ref[i, 1]),
            }
        return obs, infos

    # checkpoint support (see gptd3.rl.train)
    def rng_at_last_reset(self) -> np.random.Generator:
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = self._rng_state_at_reset
        return gen

    def set_rng(self, gen: np.random.Generator) -> None:
        self.rng = gen

    def render(self) -> None:  # no renderer: episodes go to Rerun recordings instead
        return None

    def close(self) -> None:
        return None
