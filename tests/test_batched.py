"""The seed-batched learner: a seed's model does not depend on its batch, the update is TD3's, models are SB3's."""

from __future__ import annotations

import copy
import dataclasses
import functools

import numpy as np
import pytest
import torch
from stable_baselines3 import TD3
from torch.nn import functional as F  # noqa: N812

from gptd3.agents import parts
from gptd3.rl.adapters import make_formation_vec
from gptd3.rl.batch_runs import train_batch
from gptd3.rl.batched import SeedBatch, batches
from gptd3.rl.policies import DualPathTD3Policy
from gptd3.rl.saved import load_model
from gptd3.rl.train import TrainJob


@pytest.fixture(scope="module")
def gp_path(all_gps, tmp_path_factory):
    from gptd3.models.gp import save_models

    path = tmp_path_factory.mktemp("gp") / "gp.pt"
    save_models(all_gps, path)
    return path


def _td3_1(cfg, gp_path, tmp, seed, steps=600, **hp):
    """A TD3_1 job with the pipeline's network sizes and batch, a short warm-up and budget."""
    factory, _ = parts.tracking_factories(cfg, str(gp_path), "gp", ("follower_1", "follower_2"))
    return TrainJob(
        name=f"t_s{seed}",
        algo="td3",
        seed=seed,
        total_steps=steps,
        checkpoint_every=300,
        env_factory=factory,
        policy=DualPathTD3Policy,
        hp=cfg.stage1.td3.model_copy(update={"learning_starts": 150, **hp}),
        out_dir=tmp / "models",
        ckpt_dir=tmp / "ckpt",
    )


def _formation(cfg, gp_path, tmp, seed, algo="ddpg"):
    """A from-scratch formation learner (MLP actor, four followers as four sub-environments)."""
    n = len(cfg.formation.slots_m)
    factory = functools.partial(make_formation_vec, *parts.formation_sections(cfg), str(gp_path), "gp", "direct", None)
    return TrainJob(
        name=f"{algo}_s{seed}",
        algo=algo,
        seed=seed,
        total_steps=150 * n,
        checkpoint_every=150 * n,
        env_factory=factory,
        policy="MlpPolicy",
        hp=cfg.stage2.td3.model_copy(update={"learning_starts": 200}),
        out_dir=tmp / "models",
        ckpt_dir=tmp / "ckpt",
    )


def _weights(path) -> torch.Tensor:
    m = load_model(path)
    return torch.cat([p.detach().flatten() for p in m.policy.parameters()])


def _trained(make, groups, tmp) -> dict[int, torch.Tensor]:
    """Every seed's exported weights when ``groups`` (lists of seeds) train as batches."""
    out = {}
    for g in groups:
        root = tmp / "-".join(map(str, g))
        jobs = [make(root, s) for s in g]
        train_batch(jobs)
        out.update({j.seed: _weights(j.model_path) for j in jobs})
    return out


def test_a_seed_does_not_depend_on_its_batch(cfg, gp_path, tmp_path):
    """Seeds trained alone, in a pair with another seed and all three together give the same weights, bit for bit."""
    make = functools.partial(_td3_1, cfg, gp_path)
    runs = [
        _trained(make, groups, tmp_path / str(i))
        for i, groups in enumerate([[[0], [1], [2]], [[0, 1], [2]], [[2, 0, 1]]])
    ]
    assert not torch.equal(runs[0][0], runs[0][1])
    for other in runs[1:]:
        for seed in (0, 1, 2):
            assert torch.equal(runs[0][seed], other[seed]), seed


def test_ddpg_on_the_formation_does_not_depend_on_its_batch(cfg, gp_path, tmp_path):
    """One critic, an MLP actor and four sub-environments: alone (batches of one network) and in a pair."""
    make = functools.partial(_formation, cfg, gp_path)
    alone, pair = (_trained(make, groups, tmp_path / str(i)) for i, groups in enumerate([[[3], [4]], [[3, 4]]]))
    for seed in (3, 4):
        assert torch.equal(alone[seed], pair[seed]), seed


def _autograd_td3_grads(policy, batch, gamma):
    """TD3's critic-loss gradient of ``policy`` on one batch, by autograd, as SB3's ``TD3.train`` computes it
    (without target-policy noise)."""
    obs, act, next_obs, rew, not_done = batch
    with torch.no_grad():
        next_act = policy.actor_target(next_obs).clamp(-1, 1)
        next_q = torch.cat(policy.critic_target(next_obs, next_act), dim=1).min(dim=1, keepdim=True).values
        target = rew + not_done * gamma * next_q
    policy.critic.zero_grad()
    loss = sum(F.mse_loss(q, target) for q in policy.critic(obs, act))
    loss.backward()
    return [p.grad.clone() for p in policy.critic.parameters()]


def test_one_update_is_td3s_update(cfg, gp_path, tmp_path):
    """The hand-written gradients of a batched update equal autograd's on SB3's own networks, for each seed:
    the critics' (on the weights before the update) and the actor's (on the updated critic)."""
    jobs = [_td3_1(cfg, gp_path, tmp_path, s) for s in (0, 1)]
    b = SeedBatch(jobs)
    b.start(seeded=True)
    for _ in range(200):
        b.step()
    b.target_clip = 0.0  # no target-policy noise: the reference draws none
    sample = b.buf.sample([np.random.default_rng(9), np.random.default_rng(10)], b.batch_size)
    b.buf.sample = lambda rngs, batch: sample
    b.n_updates = 1  # the next update is the second: the critics and the delayed actor step
    before = [copy.deepcopy(b.model(s).policy) for s in (0, 1)]
    b.update()
    for s in (0, 1):
        seed_batch = [t[s] for t in sample]
        want = _autograd_td3_grads(before[s], seed_batch, b.gamma)
        got = [
            b.critic.to_module_layout(s, layer, kind, path, b.critic.flat.grad)
            for _, layer, kind, path in b.critic.entries
        ]
        for g, w in zip(got, want, strict=True):
            torch.testing.assert_close(g, w, rtol=1e-4, atol=1e-6)
        # the actor's gradient: on the critic after its step, the actor before its own
        ref = before[s]
        ref.critic.load_state_dict(b.model(s).policy.critic.state_dict())
        ref.actor.zero_grad()
        (-ref.critic.q1_forward(seed_batch[0], ref.actor(seed_batch[0])).mean()).backward()
        got = [
            b.actor.to_module_layout(s, layer, kind, path, b.actor.flat.grad)
            for _, layer, kind, path in b.actor.entries
        ]
        for g, p in zip(got, ref.actor.mu.parameters(), strict=True):
            torch.testing.assert_close(g, p.grad, rtol=1e-4, atol=1e-6)


def test_every_seed_is_saved_as_an_sb3_model_that_acts_as_trained(cfg, gp_path, tmp_path):
    jobs = [_td3_1(cfg, gp_path, tmp_path, s, steps=300) for s in (0, 1)]
    train_batch(jobs)
    obs = np.random.default_rng(0).uniform(-2, 2, (5, 6)).astype(np.float32)
    actions = []
    for j in jobs:
        model = TD3.load(j.model_path, device="cpu")  # stable-baselines3's own class reads it
        assert isinstance(model.policy, DualPathTD3Policy) and model.num_timesteps == 300
        actions.append(model.predict(obs, deterministic=True)[0])
        assert model.actor.optimizer.state  # the Adam moments travel with the model (adapt fine-tunes it)
    assert not np.allclose(actions[0], actions[1])


def test_batches_split_each_recipe_and_keep_every_worker_busy(cfg, gp_path, tmp_path):
    a = [_td3_1(cfg, gp_path, tmp_path, s) for s in range(20)]
    other = [dataclasses.replace(j, name=f"o_s{j.seed}", hp=j.hp.model_copy(update={"tau": 0.01})) for j in a[:3]]
    sizes = [[j.name for j in g] for g in batches(a + other, max_seeds=10, workers=2)]
    assert [len(g) for g in sizes] == [10, 10, 3]
    assert sizes[0][0] == "t_s0" and sizes[1][0] == "t_s10" and sizes[2] == ["o_s0", "o_s1", "o_s2"]
    # fewer recipes than workers: the largest is split further, as evenly as it goes
    assert [len(g) for g in batches(a[:5], max_seeds=10, workers=2)] == [3, 2]
    assert [len(g) for g in batches(a[:1], max_seeds=10, workers=2)] == [1]


def test_a_schedule_the_batched_learner_does_not_run_is_refused(cfg, gp_path, tmp_path):
    job = _td3_1(cfg, gp_path, tmp_path, 0, train_freq=2)
    with pytest.raises(ValueError, match="train_freq"):
        SeedBatch([job])
