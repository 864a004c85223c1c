"""The TD3_1 actor of paper 5.1: two independent paths, x and y, configured into stable-baselines3.

Path x maps ``(e_x, sum e_x, delta e_x)`` to ``u_x`` and path y maps ``(e_y, sum e_y, delta e_y)`` to
``u_y``; each is three fully connected layers with ReLU between them and a tanh output. The critics are
SB3's standard twin MLPs on (observation, action). Only the actor network is replaced; SB3's TD3 runs
unchanged, and models save and load with SB3's own ``save``/``load``.
"""

from __future__ import annotations

import math

import numpy as np
import torch
from stable_baselines3.td3.policies import Actor, TD3Policy
from torch import nn

X_INPUTS = (0, 1, 2)  # e_x, sum e_x, delta e_x (see gptd3.envs.tracking.OBS_LABELS)
Y_INPUTS = (3, 4, 5)


class DualPathMLP(nn.Module):
    """``(B, 6)`` TD3_1 inputs -> ``(B, 2)`` actions in [-1, 1], x and y computed independently.

    The two paths have separate weights; they are stored stacked, ``(2, fan_in, fan_out)`` per layer, so
    that each layer of both paths is one batched matrix product (``torch.baddbmm``) instead of two small
    ones: the same function as two ``nn.Sequential`` MLPs, at about half the cost on a CPU.
    Each layer is initialised like ``nn.Linear``.
    """

    def __init__(self, hidden: list[int], activation: type[nn.Module] = nn.ReLU) -> None:
        super().__init__()
        sizes = [len(X_INPUTS), *hidden, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(nn.Parameter(torch.empty(2, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(2, 1, fan_out).uniform_(-bound, bound)))
        self.activation = activation()
        self.register_buffer("order", torch.tensor(X_INPUTS + Y_INPUTS), persistent=False)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        # (B, 6) -> (2, B, 3): path 0 sees the x inputs, path 1 the y inputs
        h = features.index_select(1, self.order).reshape(-1, 2, len(X_INPUTS)).transpose(0, 1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = torch.baddbmm(b, h, w)
            h = self.activation(h) if i < last else torch.tanh(h)
        return h.squeeze(-1).transpose(0, 1)  # (B, 2): (u_x, u_y)

    def path(self, i: int, inputs: torch.Tensor) -> torch.Tensor:
        """Path ``i`` (0 = x, 1 = y) alone on ``(B, 3)`` inputs (tests use this to check independence)."""
        h = inputs
        last = len(self.weights) - 1
        for j, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            h = h @ w[i] + b[i]
            h = self.activation(h) if j < last else torch.tanh(h)
        return h


class DualPathActor(Actor):
    """SB3's TD3 actor with its ``mu`` network replaced by :class:`DualPathMLP`."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        if self.features_dim != len(X_INPUTS) + len(Y_INPUTS):
            raise ValueError(f"DualPathActor expects the 6 TD3_1 inputs, got {self.features_dim} features")
        self.mu = DualPathMLP(list(self.net_arch), self.activation_fn)


class DualPathTD3Policy(TD3Policy):
    """TD3 policy whose actor (and target actor) is a :class:`DualPathActor`."""

    def make_actor(self, features_extractor=None) -> DualPathActor:
        actor_kwargs = self._update_features_extractor(self.actor_kwargs, features_extractor)
        return DualPathActor(**actor_kwargs).to(self.device)


class NumpyActor:
    """A trained TD3 actor evaluated in NumPy for deterministic decisions, batch-invariant.

    ``actor(obs)`` maps ``(B, 6)`` observations to ``(B, 2)`` actions as ``model.predict(obs,
    deterministic=True)`` does (float32, tanh output rescaled to the action space), with the layer
    products written as ``np.einsum`` sums: each row of a batch is then computed with the same
    operations in the same order as alone, so a batched evaluation reproduces one-at-a-time episodes to
    the bit. (Batched BLAS/torch products are not batch-invariant; they agree only to about 1e-7.)
    It reads :class:`DualPathMLP` actors and plain ``nn.Sequential`` MLPs of ``Linear``, ``ReLU`` and
    ``Tanh`` layers.
    """

    def __init__(self, model) -> None:
        mu = model.policy.actor.mu
        space = model.action_space
        self.low, self.high = space.low.astype(np.float32), space.high.astype(np.float32)
        if isinstance(mu, DualPathMLP):
            self.dual = True
            self.order = mu.order.numpy()
            self.layers = [
                (w.detach().numpy().copy(), b.detach().numpy().copy())
                for w, b in zip(mu.weights, mu.biases, strict=True)
            ]
            self.acts = [_activation(mu.activation)] * (len(self.layers) - 1) + [np.tanh]
        elif isinstance(mu, nn.Sequential):
            self.dual = False
            self.layers, self.acts = [], []
            for m in mu:
                if isinstance(m, nn.Linear):
                    self.layers.append((m.weight.detach().numpy().T.copy(), m.bias.detach().numpy().copy()))
                    self.acts.append(None)
                else:
                    if not self.acts or self.acts[-1] is not None:
                        raise TypeError(f"NumpyActor: two activations in a row in {mu}")
                    self.acts[-1] = _activation(m)
            self.acts = [a or (lambda h: h) for a in self.acts]
        else:
            raise TypeError(f"NumpyActor: unsupported actor network {type(mu).__name__}")

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float32).reshape(-1, len(X_INPUTS) + len(Y_INPUTS))
        if self.dual:
            h = h[:, self.order].reshape(-1, 2, len(X_INPUTS)).transpose(1, 0, 2)  # (2, B, 3)
            for (w, b), act in zip(self.layers, self.acts, strict=True):
                h = act(np.einsum("pbi,pio->pbo", h, w) + b)
            a = h[..., 0].T  # (B, 2)
        else:
            for (w, b), act in zip(self.layers, self.acts, strict=True):
                h = act(np.einsum("bi,io->bo", h, w) + b)
            a = h
        a = self.low + (np.float32(0.5) * (a + np.float32(1.0)) * (self.high - self.low))
        return np.clip(a, self.low, self.high)


def _activation(module: nn.Module):
    if isinstance(module, nn.ReLU):
        return lambda h: np.maximum(h, np.float32(0.0))
    if isinstance(module, nn.Tanh):
        return np.tanh
    raise TypeError(f"NumpyActor: unsupported activation {type(module).__name__}")
