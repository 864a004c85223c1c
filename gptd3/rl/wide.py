"""Actors of any input width for the sweep's ablations (issue 42): the paper's dual-path actor on a wider
observation, and the NumPy evaluation of any TD3_1-style actor.

:class:`WideDualPathMLP` is :class:`~gptd3.rl.policies.DualPathMLP` whose paths each see half of the
observation: the first half goes to the x path and the second to the y path (the layout of
:data:`gptd3.envs.observations.EXTENDED_LABELS`). The seed-batched learner stacks it as it stacks the paper's
actor (it reads the paths' weights and the input route). :class:`WideNumpyActor` is
:class:`~gptd3.rl.policies.NumpyActor` for observations of any width: a row of a batch is computed exactly as
alone. The pipeline's TD3_1 keeps the paper's six inputs; only the sweep's ablations build these.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

from gptd3.rl.policies import DualPathMLP, NumpyActor


class WideDualPathMLP(DualPathMLP):
    """``(B, width)`` inputs -> ``(B, 2)`` actions, the x path on the first ``width / 2`` inputs and the y path on
    the rest, each path three fully connected layers as in the paper's actor (initialised like ``nn.Linear``)."""

    def __init__(self, hidden: list[int], activation: type[nn.Module] = nn.ReLU, width: int = 6) -> None:
        nn.Module.__init__(self)
        if width % 2:
            raise ValueError(f"WideDualPathMLP: the observation must split into two equal halves, got width {width}")
        self.fan_in = width // 2
        sizes = [self.fan_in, *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(nn.Parameter(torch.empty(2, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(2, 1, fan_out).uniform_(-bound, bound)))
        self.activation = activation()
        self.register_buffer("order", torch.arange(width), persistent=False)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        h = features.reshape(-1, 2, self.fan_in).transpose(0, 1)  # (2, B, width / 2)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            h = self.activation(h) if i < last else torch.tanh(h)
        return h.squeeze(-1).transpose(0, 1)


class WideDualPathActor(Actor):
    """SB3's TD3 actor with its ``mu`` network replaced by a :class:`WideDualPathMLP` on all its features."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.mu = WideDualPathMLP(list(self.net_arch), self.activation_fn, self.features_dim)


class WideDualPathTD3Policy(TD3Policy):
    """TD3 policy whose actor (and target actor) is a :class:`WideDualPathActor`."""

    def make_actor(self, features_extractor=None) -> WideDualPathActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return WideDualPathActor(**actor_kwargs).to(self.device)


class WideNumpyActor(NumpyActor):
    """:class:`~gptd3.rl.policies.NumpyActor` for a dual-path or MLP actor on observations of any width."""

    def __init__(self, model) -> None:
        super().__init__(model)
        self.width = int(model.observation_space.shape[0])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float32).reshape(-1, self.width)
        if self.dual:
            half = len(self.order) // 2
            h = h[:, self.order].reshape(-1, 2, half).transpose(1, 0, 2)  # (2, B, width / 2)
            for (w, b), act in zip(self.layers, self.acts, strict=True):
                h = act(np.einsum("pbi,pio->pbo", h, w) + b)
            a = h[..., 0].T
        else:
            for (w, b), act in zip(self.layers, self.acts, strict=True):
                h = act(np.einsum("bi,io->bo", h, w) + b)
            a = h
        a = self.low + (np.float32(0.5) * (a + np.float32(1.0)) * (self.high - self.low))
        return np.clip(a, self.low, self.high)
