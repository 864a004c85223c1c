"""The seed-batched learner's replay buffers (:mod:`gptd3.rl.batched`): every seed's, stacked, filled in lockstep."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch


class SeedBuffers:
    """Every seed's replay buffer, stacked: ``(S, size, n_envs, ...)`` float32 arrays, filled in lockstep."""

    def __init__(self, S: int, size: int, n_envs: int, obs_dim: int, act_dim: int) -> None:
        self.size, self.n_envs, self.pos, self.full = size, n_envs, 0, False
        self.obs = np.zeros((S, size, n_envs, obs_dim), np.float32)
        self.next_obs = np.zeros_like(self.obs)
        self.actions = np.zeros((S, size, n_envs, act_dim), np.float32)
        self.rewards = np.zeros((S, size, n_envs), np.float32)
        self.not_done = np.zeros((S, size, n_envs), np.float32)  # 1 - done * (1 - time-out)

    def add(self, obs, next_obs, actions, rewards, not_done) -> None:
        p = self.pos
        self.obs[:, p], self.next_obs[:, p], self.actions[:, p] = obs, next_obs, actions
        self.rewards[:, p], self.not_done[:, p] = rewards, not_done
        self.pos = (p + 1) % self.size
        self.full = self.full or self.pos == 0

    def sample(self, rngs: Sequence[np.random.Generator], batch: int) -> tuple[torch.Tensor, ...]:
        """``(S, batch, ...)`` tensors of each seed's uniform draw (rows, then sub-environments) from its buffer."""
        upper = self.size if self.full else self.pos
        idx = np.stack([np.stack([r.integers(0, upper, batch), r.integers(0, self.n_envs, batch)]) for r in rngs])
        S = len(rngs)
        flat = ((np.arange(S)[:, None] * self.size + idx[:, 0]) * self.n_envs + idx[:, 1]).ravel()
        return tuple(
            torch.from_numpy(np.take(a.reshape(S * self.size * self.n_envs, -1), flat, axis=0).reshape(S, batch, -1))
            for a in (self.obs, self.actions, self.next_obs, self.rewards, self.not_done)
        )
