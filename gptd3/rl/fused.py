"""A fused TD3/DDPG learner: stable-baselines3's algorithm with its per-step overhead taken out.

A TD3 step on the 64 x 64 networks and batches of 128 is about 17 MFLOP, a quarter of a millisecond at
one core's peak; SB3 spends about 3 ms on it, most of it in per-operator dispatch and in autograd's
fixed cost per ``backward()`` call (``set_training_mode`` also walks every module twice a step).
:class:`FusedTD3` is SB3's ``TD3`` class, so collection, the replay buffer, ``save``/``load``,
checkpoints and callbacks are SB3's own, with two methods rewritten for flat ``Box`` observations and
actions:

- :meth:`FusedTD3.train`: the same update as ``TD3.train`` (clipped target-policy noise, the minimum of
  the target critics, the sum of the critics' mean squared errors, a delayed actor update on the first
  critic, Polyak averaging of both targets) with hand-written gradients (:class:`_Net`): the networks
  are ReLU MLPs whose weights are stacked, so that each layer of all critics (:class:`StackedCritic`) or
  of both TD3_1 paths is one batched matrix product, and back-propagation is at most three products per
  layer. The actor's gradient stops at the critic's weights (SB3 back-propagates into them and discards
  the result), Adam is torch's fused kernel on the optimiser's own state (:class:`_AdamStep`), the targets
  move in one ``torch._foreach_lerp_``, and batches are indexed straight out of the buffer's arrays.
- :meth:`FusedTD3._sample_action`: the exploration action from the actor's network on the last
  observation, without ``predict``'s generic path.

The learner computes the same update as SB3's TD3 (tests compare the gradients with autograd's and one
update with ``TD3.train``'s); its floating point differs in the last bits (operation order), so a seed
gives another, equally valid run: the equivalence over seeds is measured in ``reports/sweeps/learner``
and the speed by ``make bench``. ``rl.backend: sb3`` trains with SB3's own classes. DDPG is
:class:`FusedDDPG`: TD3 with one critic, no delay and the target-policy noise clipped to zero, as SB3
defines it.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import TD3
from stable_baselines3.common.policies import BaseModel
from stable_baselines3.common.preprocessing import get_action_dim
from stable_baselines3.td3.policies import TD3Policy
from torch import nn

from gptd3.rl.policies import DualPathMLP, DualPathTD3Policy


class StackedCritic(BaseModel):
    """``n_critics`` Q networks on ``(observation, action)``, their weights stacked ``(n, fan_in, fan_out)``.

    The same function as SB3's ``ContinuousCritic`` (independent MLPs with the same layer sizes, each
    initialised like ``nn.Linear``), with its ``forward`` (a tuple of ``(B, 1)`` values) and ``q1_forward``;
    :meth:`q_all` returns them stacked, ``(n, B, 1)``, in one batched product per layer.
    """

    def __init__(
        self,
        observation_space: spaces.Space,
        action_space: spaces.Box,
        net_arch: list[int],
        features_extractor: nn.Module,
        features_dim: int,
        activation_fn: type[nn.Module] = nn.ReLU,
        normalize_images: bool = True,
        n_critics: int = 2,
        share_features_extractor: bool = True,
    ) -> None:
        super().__init__(
            observation_space, action_space, features_extractor=features_extractor, normalize_images=normalize_images
        )
        self.share_features_extractor = share_features_extractor
        self.n_critics = n_critics
        sizes = [features_dim + get_action_dim(action_space), *net_arch, 1]
        self.weights = nn.ParameterList()
        self.biases = nn.ParameterList()
        for fan_in, fan_out in zip(sizes[:-1], sizes[1:], strict=True):
            bound = 1.0 / math.sqrt(fan_in)
            self.weights.append(nn.Parameter(torch.empty(n_critics, fan_in, fan_out).uniform_(-bound, bound)))
            self.biases.append(nn.Parameter(torch.empty(n_critics, 1, fan_out).uniform_(-bound, bound)))
        self.activation = activation_fn()

    def q_all(self, obs: torch.Tensor, actions: torch.Tensor, critics: int | None = None):
        """``(n, B, 1)`` values of the first ``critics`` (all by default) Q networks on flat observations."""
        n = self.n_critics if critics is None else critics
        h = torch.cat([obs, actions], dim=1).expand(n, -1, -1)
        last = len(self.weights) - 1
        for i, (w, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            w, b = w[:n], b[:n]
            h = torch.baddbmm(b, h, w)
            if i < last:
                h = self.activation(h)
        return h

    def forward(self, obs: torch.Tensor, actions: torch.Tensor) -> tuple[torch.Tensor, ...]:
        with torch.set_grad_enabled(not self.share_features_extractor):
            features = self.extract_features(obs, self.features_extractor)
        return tuple(self.q_all(features, actions).unbind(0))

    def q1_forward(self, obs: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        with torch.no_grad():
            features = self.extract_features(obs, self.features_extractor)
        return self.q_all(features, actions, critics=1)[0]


class _Fused:
    """What the fused learner's policies change in SB3's TD3 policy: a :class:`StackedCritic`, and a
    ``set_training_mode`` that walks the modules only when the mode changes (SB3 sets it twice a step; the
    networks have no dropout or batch normalisation, and no code here sets a sub-module's mode alone)."""

    def make_critic(self, features_extractor=None) -> StackedCritic:
        critic_kwargs = self._update_features_extractor(self.critic_kwargs, features_extractor)
        return StackedCritic(**critic_kwargs).to(self.device)

    def set_training_mode(self, mode: bool) -> None:
        if mode != self.training:
            super().set_training_mode(mode)


class FusedTD3Policy(_Fused, TD3Policy):
    """SB3's TD3 policy (MLP actor) with a :class:`StackedCritic`."""


class FusedDualPathTD3Policy(_Fused, DualPathTD3Policy):
    """The TD3_1 policy (dual-path actor, :class:`gptd3.rl.policies.DualPathTD3Policy`) with a
    :class:`StackedCritic`."""


FUSED_POLICIES: dict[Any, type[TD3Policy]] = {
    "MlpPolicy": FusedTD3Policy,
    DualPathTD3Policy: FusedDualPathTD3Policy,
}
"""The fused learner's policy for each policy the training jobs name."""


class _Net:
    """Manual forward and backward passes of a ReLU MLP held as stacked ``(P, fan_in, fan_out)`` weights.

    Wraps the parameters of a :class:`~gptd3.rl.policies.DualPathMLP` (P = 2 paths, tanh output), a
    :class:`StackedCritic` (P = critics, linear output) or SB3's ``nn.Sequential`` actor (P = 1, its
    ``Linear`` weights read transposed, tanh output) without copying them: the views share storage with
    the parameters, so optimiser steps and ``load_state_dict`` show through. The backward pass writes
    each parameter's ``.grad`` in the parameter's own layout.
    """

    def __init__(self, module: nn.Module) -> None:
        self.route = None
        if isinstance(module, (DualPathMLP, StackedCritic)):
            self.params = [(w, b) for w, b in zip(module.weights, module.biases, strict=True)]
            self.w = [w.detach() for w, _ in self.params]
            self.b = [b.detach() for _, b in self.params]
            self.transposed = False
            self.tanh = isinstance(module, DualPathMLP)
            if self.tanh:
                self.route = module.order
            activations = [module.activation]
        elif isinstance(module, nn.Sequential):
            linear = [m for m in module if isinstance(m, nn.Linear)]
            activations = [m for m in module if not isinstance(m, nn.Linear)]
            self.tanh = isinstance(module[-1], nn.Tanh)
            if self.tanh:
                activations = activations[:-1]
            self.params = [(m.weight, m.bias) for m in linear]
            self.w = [m.weight.detach().T.unsqueeze(0) for m in linear]
            self.b = [m.bias.detach().view(1, 1, -1) for m in linear]
            self.transposed = True
        else:
            raise TypeError(f"the fused learner cannot differentiate a {type(module).__name__}")
        if not all(isinstance(a, nn.ReLU) for a in activations):
            raise TypeError(f"the fused learner supports ReLU hidden layers, got {activations}")

    def stack(self, x: torch.Tensor) -> torch.Tensor:
        """``(B, inputs)`` -> ``(P, B, path inputs)``."""
        if self.route is None:
            return x.unsqueeze(0)
        return x.index_select(1, self.route).view(x.shape[0], 2, -1).transpose(0, 1)

    def unstack(self, y: torch.Tensor) -> torch.Tensor:
        """``(P, B, outputs)`` -> ``(B, actions)``."""
        return y[0] if self.route is None else y[..., 0].T

    def restack(self, g: torch.Tensor) -> torch.Tensor:
        """The gradient of :meth:`unstack`'s output back into ``(P, B, outputs)``."""
        return g.unsqueeze(0) if self.route is None else g.T.unsqueeze(-1)

    def _layers(self, n: int | None) -> list[tuple]:
        """Per layer: weight ``(P, in, out)``, bias, the weight transposed, whether it has one output and
        whether a ReLU follows; for the first ``n`` networks only if ``n`` is given. Views, made once."""
        cached = self.__dict__.setdefault("_by_n", {})
        if n not in cached:
            last = len(self.w) - 1
            cached[n] = [
                (w[:n], b[:n], w[:n].transpose(1, 2), w.shape[-1] == 1, i < last)
                for i, (w, b) in enumerate(zip(self.w, self.b, strict=True))
            ]
        return cached[n]

    def forward(self, h: torch.Tensor, n: int | None = None, keep: list | None = None) -> torch.Tensor:
        """Outputs of the first ``n`` stacked networks (all by default) on ``(P or 1, B, in)`` inputs;
        ``keep`` collects each layer's input for :meth:`backward`."""
        for w, b, wt, single, relu in self._layers(n):
            if keep is not None:
                keep.append(h)
            # a one-output layer is a weighted sum (as a batched matrix product it is three times slower)
            h = (h * wt).sum(-1, keepdim=True).add_(b) if single else torch.baddbmm(b, h, w)
            if relu:
                h = h.relu_()
        return h.tanh_() if self.tanh else h

    def backward(
        self,
        kept: list,
        y: torch.Tensor,
        gy: torch.Tensor,
        n: int | None = None,
        weights: bool = True,
        inputs: bool = False,
    ) -> torch.Tensor | None:
        """Back-propagate ``gy`` (the loss gradient at the output ``y``) through the layers whose inputs
        :meth:`forward` kept; with ``weights`` the parameters' ``.grad`` are set (all networks only), with
        ``inputs`` the gradient at the input is returned."""
        if weights and n is not None:
            raise ValueError("parameter gradients need every stacked network (n=None)")
        g = gy * (1 - y * y) if self.tanh else gy
        layers = self._layers(n)
        for i in range(len(layers) - 1, -1, -1):
            _, _, wt, single, _ = layers[i]
            h = kept[i]
            if weights:
                gw = (h * g).sum(1, keepdim=True).transpose(1, 2) if single else torch.bmm(h.transpose(1, 2), g)
                gb = g.sum(1, keepdim=True)
                pw, pb = self.params[i]
                if self.transposed:
                    pw.grad, pb.grad = gw[0].T.contiguous(), gb.view(-1)
                else:
                    pw.grad, pb.grad = gw, gb
            if i == 0 and not inputs:
                return None
            g = g * wt if single else torch.bmm(g, wt)
            if i > 0:
                g = torch.ops.aten.threshold_backward(g, h, 0)  # ReLU's gradient: zero where its output is
        return g


class _AdamStep:
    """One step of a torch ``Adam(fused=True)`` optimiser, without ``Optimizer.step``'s per-call bookkeeping.

    The same two kernels ``Adam.step`` runs for a fused single-group CPU optimiser (``_foreach_add_`` on the
    step counts, then ``_fused_adam_``), on the optimiser's own state tensors, so the result is the same to
    the bit (a test checks it) and the optimiser saves, loads and resumes as usual. The first step, which
    creates the state, is the optimiser's own.
    """

    def __init__(self, optimizer: torch.optim.Optimizer) -> None:
        if not isinstance(optimizer, torch.optim.Adam) or len(optimizer.param_groups) != 1:
            raise TypeError(f"the fused learner needs one-group Adam optimisers, got {optimizer}")
        group = optimizer.param_groups[0]
        if not group["fused"] or group["amsgrad"] or group["maximize"] or group["decoupled_weight_decay"]:
            raise TypeError("the fused learner needs Adam(fused=True) without amsgrad, maximize or decoupled decay")
        self.optimizer, self.group, self.params = optimizer, group, list(group["params"])
        self.state: tuple | None = None

    def step(self) -> None:
        state = self.optimizer.state.get(self.params[0])
        if not state:  # no state yet: the optimiser's own first step creates it
            self.optimizer.step()
            return
        if self.state is None or self.state[0] is not state["exp_avg"]:  # built, or replaced by load_state_dict
            states = [self.optimizer.state[p] for p in self.params]
            self.state = (
                state["exp_avg"],
                [s["exp_avg"] for s in states],
                [s["exp_avg_sq"] for s in states],
                [s["step"] for s in states],
            )
        _, exp_avgs, exp_avg_sqs, steps = self.state
        g = self.group
        torch._foreach_add_(steps, 1)
        torch._fused_adam_(
            self.params,
            [p.grad for p in self.params],
            exp_avgs,
            exp_avg_sqs,
            [],
            steps,
            amsgrad=False,
            lr=g["lr"],
            beta1=g["betas"][0],
            beta2=g["betas"][1],
            weight_decay=g["weight_decay"],
            eps=g["eps"],
            maximize=False,
            grad_scale=None,
            found_inf=None,
        )


class FusedTD3(TD3):
    """SB3's ``TD3`` with a fused :meth:`train` and a direct :meth:`_sample_action` (module docstring)."""

    def _setup_model(self) -> None:
        super()._setup_model()
        if not isinstance(self.observation_space, spaces.Box) or len(self.observation_space.shape) != 1:
            raise ValueError(f"FusedTD3 needs flat Box observations, got {self.observation_space}")
        if not isinstance(self.critic, StackedCritic):
            raise ValueError(
                f"FusedTD3 needs a StackedCritic (a policy of FUSED_POLICIES), got {type(self.critic).__name__}"
            )
        if self.replay_buffer.optimize_memory_usage or getattr(self, "n_steps", 1) != 1:
            raise ValueError("FusedTD3 supports one-step returns without optimize_memory_usage")

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        state.pop("_fused", None)  # views of this model's parameters: rebuilt on first use by a copy
        return state

    def _nets(self) -> tuple:
        """The four networks' :class:`_Net` views (actor, actor target, critic, critic target), the (target,
        source) parameter lists of the Polyak update and the actor's and critic's :class:`_AdamStep`, built
        once per policy object."""
        cache = self.__dict__.get("_fused")
        if cache is None or cache[0] is not self.policy:
            p = self.policy
            targets = [*p.critic_target.parameters(), *p.actor_target.parameters()]
            sources = [*p.critic.parameters(), *p.actor.parameters()]
            nets = (_Net(p.actor.mu), _Net(p.actor_target.mu), _Net(p.critic), _Net(p.critic_target))
            adam = (_AdamStep(p.actor.optimizer), _AdamStep(p.critic.optimizer))
            cache = self.__dict__["_fused"] = (p, *nets, targets, sources, *adam)
        return cache[1:]

    def _sample_batch(self, batch_size: int) -> tuple[torch.Tensor, ...]:
        """What ``ReplayBuffer.sample`` returns (the same random draws from NumPy's global state), as
        float32 tensors: observations, actions, next observations, rewards, dones (time-outs are not done)."""
        rb = self.replay_buffer
        upper = rb.buffer_size if rb.full else rb.pos
        rows = np.random.randint(0, upper, size=batch_size)  # noqa: NPY002 (SB3's buffer draws from the global state)
        envs = np.random.randint(0, high=rb.n_envs, size=batch_size)  # noqa: NPY002
        done = rb.dones[rows, envs]
        if rb.handle_timeout_termination:
            done = done * (1 - rb.timeouts[rows, envs])
        return tuple(
            torch.from_numpy(np.ascontiguousarray(a, dtype=np.float32))
            for a in (
                rb.observations[rows, envs],
                rb.actions[rows, envs],
                rb.next_observations[rows, envs],
                rb.rewards[rows, envs].reshape(-1, 1),
                done.reshape(-1, 1),
            )
        )

    @torch.inference_mode()
    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """``gradient_steps`` TD3 updates on batches of ``batch_size`` (module docstring); losses are not logged."""
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor, actor_target, critic, critic_target, targets, sources, actor_adam, critic_adam = self._nets()
        n_critics = self.critic.n_critics
        for _ in range(gradient_steps):
            self._n_updates += 1
            obs, act, next_obs, rew, done = self._sample_batch(batch_size)
            # target: r + gamma (1 - done) min_i Q'_i(s', clip(pi'(s') + clipped noise))
            next_act = actor_target.unstack(actor_target.forward(actor_target.stack(next_obs)))
            if self.target_policy_noise > 0:
                noise = torch.randn_like(act).mul_(self.target_policy_noise)
                next_act = next_act + noise.clamp_(-self.target_noise_clip, self.target_noise_clip)
            next_in = torch.cat([next_obs, next_act.clamp_(-1, 1)], dim=1).expand(n_critics, -1, -1)
            target_q = rew + (1 - done) * self.gamma * critic_target.forward(next_in).amin(0)
            # critics: sum over critics of the mean squared error
            kept: list = []
            q = critic.forward(torch.cat([obs, act], dim=1).expand(n_critics, -1, -1), keep=kept)
            critic.backward(kept, q, (q - target_q).mul_(2.0 / batch_size))
            critic_adam.step()
            if self._n_updates % self.policy_delay == 0:
                # actor: maximise Q_1(s, pi(s)); the gradient stops at the critic's weights
                kept_a: list = []
                a = actor.forward(actor.stack(obs), keep=kept_a)
                kept_q: list = []
                q1 = critic.forward(torch.cat([obs, actor.unstack(a)], dim=1).unsqueeze(0), n=1, keep=kept_q)
                gx = critic.backward(
                    kept_q, q1, torch.full_like(q1, -1.0 / batch_size), n=1, weights=False, inputs=True
                )
                actor.backward(kept_a, a, actor.restack(gx[0, :, obs.shape[1] :]))
                actor_adam.step()
                torch._foreach_lerp_(targets, sources, self.tau)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")

    def _sample_action(self, learning_starts: int, action_noise=None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """SB3's exploration action (uniform during the warm-up, then the actor plus clipped action noise)."""
        if self.num_timesteps < learning_starts:
            return super()._sample_action(learning_starts, action_noise, n_envs)
        actor = self._nets()[0]
        with torch.inference_mode():
            obs = torch.as_tensor(np.asarray(self._last_obs, dtype=np.float32).reshape(n_envs, -1))
            scaled = actor.unstack(actor.forward(actor.stack(obs))).numpy()
        if action_noise is not None:
            scaled = np.clip(scaled + action_noise(), -1, 1)
        return self.policy.unscale_action(scaled), scaled


class FusedDDPG(FusedTD3):
    """DDPG as SB3 defines it (TD3 with one critic, no delay and target-policy noise clipped to zero), fused."""

    def __init__(self, policy, env, **kwargs) -> None:
        kwargs["policy_kwargs"] = {"n_critics": 1, **(kwargs.get("policy_kwargs") or {})}
        super().__init__(policy, env, policy_delay=1, target_noise_clip=0.0, target_policy_noise=0.1, **kwargs)
