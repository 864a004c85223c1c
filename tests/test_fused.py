"""The fused TD3/DDPG learner (gptd3.rl.fused): its hand-written gradients are autograd's, one update is
stable-baselines3's update, its Adam step is torch's to the bit, and it trains, saves and loads as SB3 does."""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
import torch
from stable_baselines3 import TD3

from gptd3.core.numerics import resolve_workers, usable_cores
from gptd3.rl.fused import FusedDDPG, FusedDualPathTD3Policy, FusedTD3, FusedTD3Policy, StackedCritic, _AdamStep, _Net
from gptd3.rl.policies import DualPathMLP
from gptd3.rl.saved import load_model, saved_backend


class SixInputs(gym.Env):
    """A tiny deterministic env with TD3_1's shapes: 6 observations, 2 actions in [-40, 40]."""

    observation_space = gym.spaces.Box(-10.0, 10.0, (6,), np.float32)
    action_space = gym.spaces.Box(-40.0, 40.0, (2,), np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.x = self.np_random.normal(size=6).astype(np.float32)
        self.t = 0
        return self.x, {}

    def step(self, action):
        self.t += 1
        self.x = (0.9 * self.x + 0.01 * np.tile(action, 3)).astype(np.float32)
        return self.x, -float(np.square(self.x).sum()), False, self.t >= 25, {}


def _model(cls=FusedTD3, policy=FusedDualPathTD3Policy, **kw):
    kw = {
        "learning_starts": 60,
        "batch_size": 16,
        "policy_kwargs": {"net_arch": [8, 8], "optimizer_kwargs": {"fused": True}},
    } | kw
    return cls(policy, SixInputs(), seed=0, device="cpu", **kw)


def _loss_and_grads(net_module, forward, x, gy):
    """Autograd's gradients of sum(forward(x) * gy) with respect to the module's parameters and x."""
    x = x.clone().requires_grad_(True)
    params = list(net_module.parameters())
    out = forward(x)
    grads = torch.autograd.grad((out * gy).sum(), [*params, x])
    return grads[:-1], grads[-1]


@pytest.mark.parametrize("kind", ["dual-path actor", "stacked critic", "mlp actor"])
def test_hand_written_gradients_are_autograds(kind):
    torch.manual_seed(0)
    b = 9
    if kind == "dual-path actor":
        module = DualPathMLP([8, 8])
        x = torch.randn(b, 6)
    elif kind == "stacked critic":
        space = gym.spaces.Box(-1.0, 1.0, (6,), np.float32)
        module = StackedCritic(space, gym.spaces.Box(-1.0, 1.0, (2,), np.float32), [8, 8], torch.nn.Flatten(), 6)
        x = torch.randn(b, 8)
    else:
        module = torch.nn.Sequential(
            torch.nn.Linear(6, 8),
            torch.nn.ReLU(),
            torch.nn.Linear(8, 8),
            torch.nn.ReLU(),
            torch.nn.Linear(8, 2),
            torch.nn.Tanh(),
        )
        x = torch.randn(b, 6)
    net = _Net(module)
    if kind == "stacked critic":
        stacked = x.expand(2, -1, -1)
        gy = torch.randn(2, b, 1)
        ref, ref_x = _loss_and_grads(module, lambda z: module.q_all(z[:, :6], z[:, 6:]), x, gy)
    else:
        stacked = net.stack(x)
        gy_flat = torch.randn(b, 2)
        gy = net.restack(gy_flat)
        ref, ref_x = _loss_and_grads(module, module, x, gy_flat)
    with torch.no_grad():
        kept = []
        y = net.forward(stacked, keep=kept)
        gx = net.backward(kept, y, gy, inputs=True)
    for p, g in zip(module.parameters(), ref, strict=True):
        torch.testing.assert_close(p.grad, g, rtol=1e-5, atol=1e-6)
    if kind == "stacked critic":  # the input gradient of each critic, summed over critics as autograd does
        torch.testing.assert_close(gx.sum(0), ref_x, rtol=1e-5, atol=1e-6)
    elif kind == "mlp actor":
        torch.testing.assert_close(gx[0], ref_x, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("policy_delay", [1, 2])
def test_one_update_is_stable_baselines3s(policy_delay):
    """From the same state and random streams, the fused update and SB3's ``TD3.train`` move every
    parameter (critics, actor, both targets) to the same values, up to float32 rounding."""
    model = _model(policy_delay=policy_delay)
    model.learn(80)  # a buffer to sample from
    fused, ref = copy.deepcopy(model), copy.deepcopy(model)
    for train in (fused.train, lambda n, b: TD3.train(ref, n, b)):
        np.random.seed(5)  # noqa: NPY002 (the buffer samples from the global state)
        torch.manual_seed(5)
        train(4, 16)
    moved = False
    for (name, a), (_, b), (_, before) in zip(
        fused.policy.state_dict().items(),
        ref.policy.state_dict().items(),
        model.policy.state_dict().items(),
        strict=True,
    ):
        torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-6, msg=name)
        moved |= not torch.equal(a, before)
    assert moved


def test_adam_step_is_torchs_to_the_bit():
    torch.manual_seed(1)
    p1 = [torch.nn.Parameter(torch.randn(3, 4)), torch.nn.Parameter(torch.randn(4))]
    p2 = [torch.nn.Parameter(p.detach().clone()) for p in p1]
    o1, o2 = torch.optim.Adam(p1, lr=1e-2, fused=True), torch.optim.Adam(p2, lr=1e-2, fused=True)
    step = _AdamStep(o2)
    for _ in range(4):
        grads = [torch.randn_like(p) for p in p1]
        for p, q, g in zip(p1, p2, grads, strict=True):
            p.grad, q.grad = g.clone(), g.clone()
        o1.step()
        step.step()
    for p, q in zip(p1, p2, strict=True):
        assert torch.equal(p, q)
    assert torch.equal(o1.state[p1[0]]["step"], o2.state[p2[0]]["step"])


def test_adam_step_refuses_what_it_does_not_compute():
    p = [torch.nn.Parameter(torch.zeros(2))]
    with pytest.raises(TypeError, match="fused=True"):
        _AdamStep(torch.optim.Adam(p, foreach=True))


def test_same_seed_same_model_and_saved_models_load_as_fused(tmp_path):
    a = _model()
    a.learn(150)
    b = _model()  # built after a has trained: SB3 seeds the global random states a model samples from
    b.learn(150)
    for x, y in zip(a.policy.parameters(), b.policy.parameters(), strict=True):
        assert torch.equal(x, y)
    a.save(tmp_path / "a.zip")
    assert saved_backend(tmp_path / "a.zip") == "fused"
    loaded = load_model(tmp_path / "a.zip")
    assert isinstance(loaded, FusedTD3)
    obs = np.zeros((3, 6), np.float32)
    np.testing.assert_array_equal(loaded.predict(obs, deterministic=True)[0], a.predict(obs, deterministic=True)[0])
    sb3 = TD3("MlpPolicy", SixInputs(), seed=0, device="cpu")
    sb3.save(tmp_path / "s.zip")
    assert saved_backend(tmp_path / "s.zip") == "sb3" and type(load_model(tmp_path / "s.zip")) is TD3


def test_ddpg_is_td3_with_one_critic_and_no_delay():
    d = _model(FusedDDPG, FusedTD3Policy)
    assert (d.policy_delay, d.target_noise_clip, d.critic.n_critics) == (1, 0.0, 1)
    before = [p.detach().clone() for p in d.actor.parameters()]
    d.learn(100)
    assert any(not torch.equal(p, q) for p, q in zip(d.actor.parameters(), before, strict=True))


def test_fused_learner_refuses_an_autograd_critic():
    with pytest.raises(ValueError, match="StackedCritic"):
        FusedTD3("MlpPolicy", SixInputs(), device="cpu")


def test_workers_auto_is_the_usable_cores():
    assert resolve_workers("auto") == usable_cores() >= 1
    assert resolve_workers(10_000) == usable_cores()
    assert resolve_workers("auto", tasks=1) == 1
    for bad in (0, -1, "many", True, 1.5):
        with pytest.raises(ValueError, match="workers"):
            resolve_workers(bad)
