"""The seed batch's environments stepped as one batch give every seed the transitions its own environment gives,
to the bit, on every training backend they run (and the learner trains the same models with and without)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from gptd3.agents import parts
from gptd3.envs.seed_batch import SeedTrackingEnvs, supported
from gptd3.rl.batched import SeedBatch
from gptd3.rl.policies import DualPathTD3Policy
from gptd3.rl.train import TrainJob

ROBOTS = ("follower_1", "follower_2", "follower_3")
CASES = [("gp", False), ("gp_posterior", False), ("gp_randomised", False), ("gp_randomised", True), ("nominal", False)]


@pytest.fixture(scope="module")
def gp_path(all_gps, tmp_path_factory):
    from gptd3.models.gp import save_models

    path = tmp_path_factory.mktemp("gp") / "gp.pt"
    save_models(all_gps, path)
    return path


def _factory(cfg, gp_path, backend, residual):
    gp = None if backend == "nominal" else str(gp_path)
    return parts.tracking_factories(cfg, gp, backend, ROBOTS, residual=residual)[0]


def _job(cfg, factory, tmp_path, **kw) -> TrainJob:
    """A TD3_1 job of seed 0 in ``factory``'s environment with stage 1's hyperparameters (``kw`` overrides)."""
    base = dict(name="t_s0", algo="td3", seed=0, env_factory=factory, policy=DualPathTD3Policy, hp=cfg.stage1.td3)
    return TrainJob(**(base | {"out_dir": tmp_path, "ckpt_dir": tmp_path} | kw))


@pytest.mark.parametrize(("backend", "residual"), CASES)
def test_every_seed_steps_as_its_own_environment(cfg, gp_path, backend, residual, steps_as_alone):
    steps_as_alone(_factory(cfg, gp_path, backend, residual), [3, 11, 4])


def test_recording_or_mixed_environments_step_alone(cfg, gp_path):
    factory = _factory(cfg, gp_path, "gp", False)
    assert not supported([factory(), _factory(cfg, gp_path, "nominal", False)()])
    rec = factory()
    rec.record = True
    assert not supported([factory(), rec])
    with pytest.raises(ValueError, match="SeedTrackingEnvs"):
        SeedTrackingEnvs([])


@pytest.mark.parametrize(("backend", "residual"), [("gp_randomised", False), ("gp_posterior", True)])
def test_the_learner_trains_the_same_models_with_and_without_batched_environments(
    cfg, gp_path, tmp_path, backend, residual
):
    job = _job(cfg, _factory(cfg, gp_path, backend, residual), tmp_path, total_steps=450, checkpoint_every=300)
    job = dataclasses.replace(job, hp=cfg.stage1.td3.model_copy(update={"learning_starts": 150}))
    jobs = [dataclasses.replace(job, name=f"t_s{s}", seed=s) for s in (0, 1)]
    runs = []
    for fast in (True, False):
        b = SeedBatch(jobs, fast_envs=fast)
        assert (b.envs is not None) == fast
        b.start(seeded=True)
        for _ in range(job.total_steps):
            b.learn_step()
        runs.append(b)
    a, b = runs
    for k in ("actor", "critic", "actor_t", "critic_t"):
        torch.testing.assert_close(getattr(a, k).flat, getattr(b, k).flat, rtol=0, atol=0)
    assert a.curves == b.curves and len(a.curves[0]) >= 2
    for k in ("obs", "next_obs", "actions", "rewards", "not_done"):
        np.testing.assert_array_equal(getattr(a.buf, k), getattr(b.buf, k))


def test_a_device_torch_cannot_use_is_refused_in_one_line(cfg, gp_path, tmp_path, monkeypatch):
    from gptd3.core.config import ConfigError, with_overrides
    from gptd3.rl.batched import learner_device

    assert learner_device("cpu") == torch.device("cpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    with pytest.raises(ValueError, match="rl.device: cuda, but torch sees no CUDA device"):
        learner_device("cuda")
    with pytest.raises(ConfigError, match="rl.device"):
        with_overrides(cfg, {"rl.device": "gpu"})
    job = _job(cfg, _factory(cfg, gp_path, "gp", False), tmp_path, total_steps=10, checkpoint_every=10, device="cuda")
    assert job.fingerprint != dataclasses.replace(job, device="cpu").fingerprint  # a GPU's results differ
    with pytest.raises(ValueError, match="no CUDA device"):
        SeedBatch([job])
