"""FormationEnv (PettingZoo) and the SB3 parameter-sharing adapter."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from pettingzoo.test import parallel_api_test
from stable_baselines3 import TD3

from gptd3.agents import parts
from gptd3.core.config import with_overrides
from gptd3.envs.formation import consensus_error
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.adapters import FollowerVecEnv

FOLLOWERS = ["follower_1", "follower_2", "follower_3", "follower_4"]


@pytest.fixture(scope="module")
def predictor(all_gps):
    return FastGPPredictor(all_gps)


def _env(cfg, predictor, backend="gp", **kw):
    return parts.formation_env(cfg, parts.dynamics(backend, cfg, FOLLOWERS, predictor, leader=True), **kw)


def test_parallel_api(cfg, predictor):
    parallel_api_test(_env(cfg, predictor), num_cycles=200)
    parallel_api_test(_env(cfg, predictor, "mujoco"), num_cycles=50)
    parallel_api_test(_env(cfg, predictor, "kinematic"), num_cycles=50)


def test_consensus_error_by_hand():
    slots = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert consensus_error(slots + 5.0, slots) == pytest.approx([0, 0, 0])  # any translation of the slots
    pos = slots.copy()
    pos[2] += [0.3, 0.4]  # follower 3 is 0.5 m off
    assert consensus_error(pos, slots) == pytest.approx([0.5, 0.5, 1.0])


HAND = {
    "scenario.path": "circle",
    "scenario.paths.circle.center_m": [0.8, 0.8],
    "scenario.paths.circle.radius_m": 0.8,
    "formation.slots_m.follower_1": [-0.15, 0.10],
    "formation.starts.follower_1": [0.0, 0.0, 0.0],
    "formation.starts.follower_2": [-0.5, -0.2, 0.0],
    "formation.neighbour_scale_m": 0.5,
    "stage2.k_d2": 50.0,
    "stage2.k_c": 1.0,
    "stage1.action_range": 40.0,
    "stage2.action_range": 2.5,
}
"""The paper's (and our V formation's) values that the hand-computed numbers below use, set here so that
they hold whatever params.yaml says."""


def test_errors_rewards_and_starts(cfg, predictor):
    cfg = with_overrides(cfg, HAND)
    env = _env(cfg, predictor, record=True)
    obs, infos = env.reset(seed=0)
    assert env.pose == pytest.approx(np.array([cfg.formation.starts[a] for a in FOLLOWERS]))
    # follower_1 starts at (0, 0); its slot target at k = 0 is (0.8 - 0.15, 0.10)
    assert infos["follower_1"]["e_d"] == pytest.approx(np.hypot(0.65, 0.10))
    assert obs["follower_1"].shape == (12,)
    # neighbours in follower_1's frame (heading 0): follower_2 at (-0.5, -0.2) -> (-0.5, -0.2) / 0.5
    assert obs["follower_1"][6:8] == pytest.approx([-1.0, -0.4])
    e_d0 = np.array([infos[a]["e_d"] for a in FOLLOWERS])
    e_c0 = np.array([infos[a]["e_c"] for a in FOLLOWERS])
    obs, rew, term, trunc, infos = env.step({a: np.array([0.5, 0.0]) for a in FOLLOWERS})
    e_d1 = np.array([infos[a]["e_d"] for a in FOLLOWERS])
    e_c1 = np.array([infos[a]["e_c"] for a in FOLLOWERS])
    expect = 50.0 * (e_d0 - e_d1) + 1.0 * (e_c0 - e_c1)
    assert [rew[a] for a in FOLLOWERS] == pytest.approx(expect)
    assert not any(term.values()) and not any(trunc.values())
    # the action range fits TD3_1 + TD3_2: 0.5 * 42.5 = 21.25 on both wheels
    assert infos["follower_3"]["u_l"] == pytest.approx(21.25)


def test_adapter_shares_one_buffer(cfg, predictor, all_gps):
    """All four followers' transitions land in the one replay buffer of one SB3 model."""
    t1_env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, ["follower_1"], predictor), ["follower_1"])
    td3_1 = TD3("MlpPolicy", t1_env, policy_kwargs={"net_arch": [16]}, seed=0, device="cpu")
    venv = FollowerVecEnv(_env(cfg, predictor), "compensation", td3_1)
    assert venv.num_envs == 4 and venv.observation_space.shape == (8,)
    td3_2 = TD3(
        "MlpPolicy",
        venv,
        learning_starts=20,
        buffer_size=1000,
        batch_size=16,
        policy_kwargs={"net_arch": [16]},
        seed=0,
        device="cpu",
    )
    before = [p.detach().clone() for p in td3_1.policy.parameters()]
    td3_2.learn(800)  # SB3 counts transitions: 200 formation steps, across an automatic reset at 150
    buf = td3_2.replay_buffer
    assert buf.pos == 200 and buf.n_envs == 4
    obs = buf.observations[:200]  # (steps, followers, obs)
    # each column is a different follower: their neighbour observations differ
    assert not np.allclose(obs[:, 0], obs[:, 1]) and not np.allclose(obs[:, 2], obs[:, 3])
    # TD3_1 is frozen: its weights did not move while TD3_2 learned
    for a, b in zip(before, td3_1.policy.parameters(), strict=True):
        assert torch.equal(a, b)
    assert not any(p.requires_grad for p in td3_1.policy.actor.parameters())


def test_adapter_action_composition(cfg, predictor):
    cfg = with_overrides(cfg, {"stage1.action_range": 40.0, "stage2.action_range": 2.5})  # the paper's ranges
    t1_env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, ["follower_1"], predictor), ["follower_1"])
    td3_1 = TD3("MlpPolicy", t1_env, policy_kwargs={"net_arch": [16]}, seed=0, device="cpu")
    venv = FollowerVecEnv(_env(cfg, predictor), "compensation", td3_1)
    obs = venv.reset()
    a1 = venv.td3_1_action
    assert obs[:, 6:] == pytest.approx(a1.astype(np.float32))
    a2 = np.full((4, 2), 1.0)
    env_a = venv.env_actions(a2)
    assert env_a * 42.5 == pytest.approx(40.0 * a1 + 2.5)  # u = 40 a1 + 2.5 a2
    direct = FollowerVecEnv(_env(cfg, predictor), "direct")
    assert direct.observation_space.shape == (12,)
    assert direct.env_actions(np.ones((4, 2))) * 42.5 == pytest.approx(np.full((4, 2), 40.0))
    assert FollowerVecEnv(_env(cfg, predictor), "compensation_no_action", td3_1).observation_space.shape == (6,)
    with pytest.raises(ValueError, match="needs the frozen TD3_1"):
        FollowerVecEnv(_env(cfg, predictor), "compensation")
