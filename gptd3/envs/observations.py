"""The extended TD3_1 observation of the observation ablation (issue 42): the paper's six errors and what
Kanayama's law uses beside them.

The paper's dual-path actor sees ``(e_x, sum e_x, delta e_x)`` on its x path and the same of y on its y path
(:data:`gptd3.envs.tracking.OBS_LABELS`). Kanayama's law, and the residual TD3_1 built on it, also uses the
robot's heading error to the reference and the reference's own velocity (its feedforward). The extended
observation adds, to each path's three errors, the same five quantities (:data:`EXTRA_LABELS`), each scaled to
about unit size (:data:`EXTRA_SCALES`): the heading error to the reference, the robot's measured twist and the
reference's velocity, all read from the information every tracking environment already returns. It is laid
out path by path, :data:`EXTENDED_LABELS`, so that a dual-path actor routes its first half to the x path and
its second half to the y path, and an MLP actor sees every input.

Only the sweep's ablations use this module (``make sweep ... --ablation``); the pipeline's TD3_1 keeps the
paper's observation.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from gptd3.envs.tracking import OBS_LABELS, VALIDATION_SEED, make_tracking_env

EXTRA_LABELS = ("ref_e_theta", "v_meas", "omega_meas", "ref_v", "ref_omega")
"""The information keys the extended observation adds (heading error to the reference, the measured twist, the
reference's velocity)."""

EXTRA_SCALES = (np.pi, 0.2, 1.0, 0.2, 1.0)
"""What each of :data:`EXTRA_LABELS` is divided by: pi rad, 0.2 m/s (above the robots' top speed), 1 rad/s."""

EXTENDED_LABELS = (*OBS_LABELS[:3], *EXTRA_LABELS, *OBS_LABELS[3:], *EXTRA_LABELS)
"""The extended observation: the x path's inputs (three x errors and the extras), then the y path's."""


def extras(info: dict) -> np.ndarray:
    """The scaled :data:`EXTRA_LABELS` of one step's information: ``(5,)`` for one episode, ``(B, 5)`` for a
    batch (a batch's information holds an array per key)."""
    cols = [np.asarray(info[k], dtype=np.float64) / s for k, s in zip(EXTRA_LABELS, EXTRA_SCALES, strict=True)]
    return np.stack(cols, axis=-1)


def extend(obs: np.ndarray, info: dict) -> np.ndarray:
    """The paper's observation ``(6,)`` or ``(B, 6)`` and its step information -> the extended observation
    (:data:`EXTENDED_LABELS`), float32."""
    obs = np.asarray(obs, dtype=np.float32)
    e = extras(info).astype(np.float32)
    return np.concatenate([obs[..., :3], e, obs[..., 3:], e], axis=-1)


class ExtendedObservation(gym.Wrapper):
    """A tracking environment whose observation is :func:`extend`'s (the checkpoint hooks pass through)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        clip = float(env.observation_space.high[0])
        self.observation_space = gym.spaces.Box(-clip, clip, shape=(len(EXTENDED_LABELS),), dtype=np.float32)

    def reset(self, **kw: Any):
        obs, info = self.env.reset(**kw)
        return extend(obs, info), info

    def step(self, action):
        obs, r, terminated, truncated, info = self.env.step(action)
        return extend(obs, info), r, terminated, truncated, info

    def rng_at_last_reset(self) -> np.random.Generator:
        return self.env.unwrapped.rng_at_last_reset()

    def set_rng(self, gen: np.random.Generator) -> None:
        self.env.unwrapped.set_rng(gen)


def make_extended_tracking_env(*args: Any, **kw: Any) -> ExtendedObservation:
    """:func:`gptd3.envs.tracking.make_tracking_env`'s environment with the extended observation."""
    return ExtendedObservation(make_tracking_env(*args, **kw))


def extended_validation_return(
    task, robot, plant, gp_path, backend, robots, reward, episodes: int, model, residual=None, randomisation=None
) -> float:
    """:func:`gptd3.envs.tracking.validation_return` (the model-selection score, same arguments) in the extended
    observation: the mean return of ``episodes`` fixed episodes from the training distribution. (That function
    builds its own environment; this one builds the same one wrapped.)"""
    env = make_extended_tracking_env(task, robot, plant, gp_path, backend, robots, reward, residual, randomisation)
    total = 0.0
    for i in range(episodes):
        obs, _ = env.reset(seed=VALIDATION_SEED + i)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, _ = env.step(action)
            total += float(r)
            done = terminated or truncated
    return total / episodes
