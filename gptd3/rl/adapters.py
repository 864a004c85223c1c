"""Parameter sharing for stable-baselines3: each follower of a ``FormationEnv`` as one sub-environment.

:class:`FollowerVecEnv` is an SB3 ``VecEnv`` over a single PettingZoo ``FormationEnv``: ``num_envs`` is
the number of followers, so one SB3 model (one policy, one replay buffer) collects one transition per
follower at every step. Modes:

* ``compensation`` (TD3_2, paper 4.3): observation = the other followers' positions in the follower's
  frame + the frozen TD3_1 action; action = a correction ``a2 in [-1, 1]^2`` scaled to
  ``stage2.action_range`` and added to TD3_1's ``stage1.action_range * a1``.
* ``compensation_no_action`` (ablation): as above without the TD3_1 action in the observation.
* ``direct`` (DDPG/TD3 from scratch): observation = the TD3_1 inputs + the neighbour positions; action
  scaled to the full TD3_1 range.

TD3_1 is frozen: its actor runs under ``torch.no_grad`` with ``requires_grad`` off, outside any optimiser.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.vec_env import VecEnv

from gptd3.core.config import FormationConfig, PlantChange, PlantConfig, RobotConfig, Stage2Config
from gptd3.envs.dynamics import Dynamics, make_dynamics
from gptd3.envs.formation import FormationEnv
from gptd3.envs.tracking import ControlTask
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.saved import load_model

MODES = ("compensation", "compensation_no_action", "direct")


class FrozenActor:
    """A TD3_1 actor for inference only: ``(B, 6)`` observations -> ``(B, 2)`` actions in [-1, 1]."""

    def __init__(self, model) -> None:
        self.actor = model.policy.actor
        self.actor.eval()
        for p in self.actor.parameters():
            p.requires_grad_(False)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return self.actor(torch.as_tensor(obs, dtype=torch.float32)).numpy().astype(np.float64)


class FollowerView:
    """How a learned formation policy sees the followers (one row each) and how its actions reach the
    formation environment, for one adapter mode (see the module docstring).

    Shared by :class:`FollowerVecEnv` (training) and the evaluation policies of :mod:`gptd3.agents.formations`,
    so that a policy is evaluated exactly as it was trained.

    Args:
        env: The formation environment.
        mode: One of :data:`MODES`.
        td3_1: The frozen stage-1 policy (an SB3 model or a :class:`FrozenActor`); needed by the
            compensation modes.
    """

    def __init__(self, env: FormationEnv, mode: str = "compensation", td3_1: Any = None) -> None:
        if mode not in MODES:
            raise ValueError(f"mode: expected one of {', '.join(MODES)}, got {mode!r}")
        if mode != "direct" and td3_1 is None:
            raise ValueError(f"mode {mode!r} needs the frozen TD3_1 policy")
        self.env = env
        self.mode = mode
        self.td3_1 = td3_1 if td3_1 is None or isinstance(td3_1, FrozenActor) else FrozenActor(td3_1)
        self.range_1 = env.task.action_range
        self.range_2 = env.stage2.action_range
        n_neigh = 2 * (env.n - 1)
        self.obs_dim = {"compensation": n_neigh + 2, "compensation_no_action": n_neigh, "direct": 6 + n_neigh}[mode]
        self.agents = list(env.possible_agents)
        self._a1 = np.zeros((env.n, 2))

    def convert(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The environment's observations -> this mode's ``(N, obs_dim)`` float32 inputs (and, in the
        compensation modes, TD3_1's actions for them, kept for :meth:`env_actions`)."""
        full = np.stack([obs[a] for a in self.agents])  # (N, 12)
        if self.mode == "direct":
            return full.astype(np.float32)
        self._a1 = self.td3_1(full[:, :6])
        neigh = full[:, 6:]
        if self.mode == "compensation_no_action":
            return neigh.astype(np.float32)
        return np.concatenate([neigh, self._a1], axis=1).astype(np.float32)

    def env_actions(self, actions: np.ndarray) -> np.ndarray:
        """This mode's actions ``(N, 2)`` -> the formation env's normalised actions."""
        a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
        if self.mode == "direct":
            u = self.range_1 * a
        else:
            u = self.range_1 * self._a1 + self.range_2 * a
        return u / self.env.action_range

    @property
    def td3_1_action(self) -> np.ndarray:
        """TD3_1's actions ``(N, 2)`` for the last converted observation (compensation modes)."""
        return self._a1.copy()


class FollowerVecEnv(VecEnv):
    """The followers of one formation as an SB3 ``VecEnv`` (see the module docstring); the arguments are
    those of :class:`FollowerView`."""

    def __init__(self, env: FormationEnv, mode: str = "compensation", td3_1: Any = None) -> None:
        self.view = FollowerView(env, mode, td3_1)
        self.env = env
        self.mode = mode
        clip = env.task.observation.clip
        obs_space = gym.spaces.Box(-clip, clip, shape=(self.view.obs_dim,), dtype=np.float32)
        act_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.render_mode = None
        super().__init__(env.n, obs_space, act_space)
        self.agents = self.view.agents
        self._actions = np.zeros((env.n, 2))

    def env_actions(self, actions: np.ndarray) -> np.ndarray:
        """See :meth:`FollowerView.env_actions`."""
        return self.view.env_actions(actions)

    @property
    def td3_1_action(self) -> np.ndarray:
        """See :attr:`FollowerView.td3_1_action`."""
        return self.view.td3_1_action

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> np.ndarray:
        seed = self._seeds[0] if self._seeds else None
        obs, infos = self.env.reset(seed=seed)
        self._reset_seeds()
        self.reset_infos = [infos[a] for a in self.agents]
        return self.view.convert(obs)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self):
        act = self.env_actions(self._actions)
        obs, rew, term, trunc, infos = self.env.step({a: act[i] for i, a in enumerate(self.agents)})
        rewards = np.array([rew[a] for a in self.agents], dtype=np.float32)
        terminated = np.array([term[a] for a in self.agents])
        truncated = np.array([trunc[a] for a in self.agents])
        dones = terminated | truncated
        info_list = [dict(infos[a]) for a in self.agents]
        vec_obs = self.view.convert(obs)
        if dones.any():  # every follower ends together: reset the formation
            for i, info in enumerate(info_list):
                info["terminal_observation"] = vec_obs[i]
                info["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            vec_obs = self.reset()
        return vec_obs, rewards, dones, info_list

    def close(self) -> None:
        self.env.close()

    def _indices(self, indices) -> Sequence[int]:
        if indices is None:
            return range(self.num_envs)
        return [indices] if isinstance(indices, int) else indices

    def get_attr(self, attr_name: str, indices=None) -> list:
        return [getattr(self.env, attr_name) for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.env, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list:
        # one formation behind every sub-environment: call it once, answer for each index
        idx = list(self._indices(indices))
        result = getattr(self.env, method_name)(*method_args, **method_kwargs)
        return [result] * len(idx)

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(self._indices(indices))


# Factories (a formation job's env_factory, so this module is in its code digest,
# gptd3.rl.train.TrainJob.code_modules: editing them moves the fingerprints).


def formation_dynamics(
    robot: RobotConfig,
    plant: PlantConfig | None,
    formation: FormationConfig,
    backend: str,
    predictor: FastGPPredictor | None = None,
    change: PlantChange | None = None,
    mismatch: Mapping[str, str] | None = None,
) -> Dynamics:
    """The backend of every follower of the formation (``predictor`` is needed for ``gp``, ``plant`` for the
    true plants); a physical scene also holds the leader's body, so followers can touch it."""
    names = list(formation.slots_m)
    return make_dynamics(backend, robot, plant, names, predictor, change, leader=True, mismatch=mismatch)


def formation_env(
    task: ControlTask,
    formation: FormationConfig,
    stage2: Stage2Config,
    dyn: Dynamics,
    train: bool = True,
    record: bool = False,
) -> FormationEnv:
    """The formation on ``dyn``; training starts are jittered by ``stage2.train_start_jitter_*``."""
    jitter = (stage2.train_start_jitter_m, stage2.train_start_jitter_rad) if train else (0.0, 0.0)
    return FormationEnv(task, formation, stage2, dyn, jitter=jitter, record=record)


def make_formation_vec(
    task: ControlTask,
    formation: FormationConfig,
    stage2: Stage2Config,
    robot: RobotConfig,
    plant: PlantConfig | None,
    gp_path: str | None,
    backend: str,
    mode: str,
    td3_1_path: str | None,
    train: bool = True,
    record: bool = False,
    change: PlantChange | None = None,
    mismatch: Mapping[str, str] | None = None,
) -> FollowerVecEnv:
    """The followers of a formation as an SB3 VecEnv, from picklable arguments (a training job's factory)."""
    names = list(formation.slots_m)
    predictor = FastGPPredictor(gp_mod.load_models(gp_path), names) if backend == "gp" else None
    dyn = formation_dynamics(robot, plant, formation, backend, predictor, change, mismatch)
    env = formation_env(task, formation, stage2, dyn, train, record)
    return FollowerVecEnv(env, mode, FrozenActor(load_model(td3_1_path)) if td3_1_path else None)
