"""The dual-path TD3_1 actor inside stable-baselines3: independence, SB3 save/load."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from stable_baselines3 import TD3

from gptd3.agents import parts
from gptd3.rl.policies import DualPathActor, DualPathMLP, DualPathTD3Policy


def test_paths_are_independent():
    torch.manual_seed(0)
    net = DualPathMLP([16, 16])
    x = torch.randn(8, 6)
    out = net(x)
    assert out.shape == (8, 2) and out.abs().max() <= 1.0
    x2 = x.clone()
    x2[:, [0, 1, 2]] += 5.0  # change only the x inputs
    out2 = net(x2)
    assert torch.equal(out[:, 1], out2[:, 1]) and not torch.equal(out[:, 0], out2[:, 0])
    x3 = x.clone()
    x3[:, [3, 4, 5]] -= 3.0
    assert torch.equal(net(x3)[:, 0], out[:, 0])
    # the batched implementation equals running each path on its own three inputs
    torch.testing.assert_close(out[:, 0:1], net.path(0, x[:, :3]))
    torch.testing.assert_close(out[:, 1:2], net.path(1, x[:, 3:]))
    # three fully connected layers per path
    assert [tuple(w.shape) for w in net.weights] == [(2, 3, 16), (2, 16, 16), (2, 16, 1)]


def test_sb3_policy_save_load(cfg, all_gps, tmp_path):
    from gptd3.models.predictor import FastGPPredictor

    env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, ["follower_1"], FastGPPredictor(all_gps)), ["follower_1"])
    model = TD3(
        DualPathTD3Policy,
        env,
        policy_kwargs={"net_arch": {"pi": [16, 16], "qf": [32, 32]}},
        learning_starts=10,
        seed=0,
        device="cpu",
    )
    assert isinstance(model.actor, DualPathActor) and isinstance(model.actor_target, DualPathActor)
    model.learn(30)
    obs = np.random.default_rng(0).normal(size=(5, 6)).astype(np.float32)
    a1, _ = model.predict(obs, deterministic=True)
    model.save(tmp_path / "m.zip")
    loaded = TD3.load(tmp_path / "m.zip", device="cpu")
    a2, _ = loaded.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)
    assert isinstance(loaded.actor, DualPathActor)


def test_wrong_input_size_is_refused(cfg):
    import gymnasium as gym

    env_like = gym.spaces.Box(-1, 1, (8,), np.float32)
    with pytest.raises(ValueError, match="expects the 6 TD3_1 inputs"):
        DualPathTD3Policy(env_like, gym.spaces.Box(-1, 1, (2,), np.float32), lambda _: 1e-3)
