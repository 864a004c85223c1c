"""Training jobs: checkpoints, an interrupted run resumes to the same result, finished runs are reused."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from gptd3.agents import parts
from gptd3.agents.jobs import tracking_jobs
from gptd3.core.config import with_overrides
from gptd3.core.paths import Paths
from gptd3.rl.policies import DualPathTD3Policy
from gptd3.rl.runner import run_jobs, train_one
from gptd3.rl.saved import load_model
from gptd3.rl.train import TrainJob


def _job(cfg, tmp, gp_path, name="t", validate=False, backend="batched"):
    hp = cfg.stage1.td3.model_copy(
        update=dict(learning_starts=150, batch_size=32, buffer_size=1000, actor_hidden=(8, 8), critic_hidden=(16, 16))
    )
    robots = ("follower_1", "follower_2")
    small = with_overrides(cfg, {"stage1.validation_episodes": 2})
    factory, val = parts.tracking_factories(small, str(gp_path), "gp", robots)
    val = val if validate else None
    return TrainJob(
        name=name,
        algo="td3",
        seed=3,
        total_steps=600,
        checkpoint_every=300,
        env_factory=factory,
        policy=DualPathTD3Policy,
        hp=hp,
        out_dir=tmp / "models",
        ckpt_dir=tmp / "ckpt",
        validate=val,
        backend=backend,
    )


def _weights(path):
    m = load_model(path)
    return torch.cat([p.detach().flatten() for p in m.policy.parameters()])


@pytest.mark.parametrize(
    ("backend", "validate"),
    [("batched", False), ("batched", True), ("sb3", False)],
    ids=["last-model", "best-model", "sb3"],
)
def test_resume_reproduces_uninterrupted_run(cfg, all_gps, tmp_path, backend, validate):
    """On either learner (rl.backend)."""
    from gptd3.models.gp import save_models

    gp_path = tmp_path / "gp.pt"
    save_models(all_gps, gp_path)
    a = _job(cfg, tmp_path / "a", gp_path, validate=validate, backend=backend)
    summary = train_one(a)
    assert summary["resumed_from"] == 0 and a.model_path.is_file()
    assert type(load_model(a.model_path)).__name__ == "TD3"  # either learner saves a stable-baselines3 TD3

    b = _job(cfg, tmp_path / "b", gp_path, validate=validate, backend=backend)
    part = train_one(b, stop_after=300)  # "interrupted" after the first checkpoint
    assert part == {"name": "t", "interrupted_at": 300}
    assert not b.model_path.exists()  # no final model from an interrupted run
    resumed = train_one(b)
    assert resumed["resumed_from"] == 300
    torch.testing.assert_close(_weights(a.model_path), _weights(b.model_path), rtol=0, atol=0)
    ca, cb = (json.loads(j.curve_path.read_text()) for j in (a, b))
    assert ca["episode_return"] == cb["episode_return"]
    assert ca["validation"] == cb["validation"]
    if validate:  # scored at the checkpoint (300) and at the end (600); the best one was exported
        steps = [s for s, _ in ca["validation"]["scores"]]
        assert steps == [300, 600] and ca["validation"]["best_step"] in steps

    again = train_one(b)  # finished: reused, not retrained
    assert again["reused"] is True


def test_fingerprint_tracks_settings(cfg, tmp_path):
    a = _job(cfg, tmp_path, tmp_path / "gp.pt")
    b = dataclasses.replace(a, seed=4)
    c = dataclasses.replace(a, hp=a.hp.model_copy(update={"learning_rate": 0.01}))
    d = dataclasses.replace(a, checkpoint_every=150)
    e = dataclasses.replace(a, settings={"anything": 1})
    f = dataclasses.replace(a, backend="sb3")
    assert len({a.fingerprint, b.fingerprint, c.fingerprint, d.fingerprint, e.fingerprint, f.fingerprint}) == 6
    assert a.fingerprint == _job(cfg, tmp_path, tmp_path / "gp.pt").fingerprint


def test_stage1_fingerprints_cover_every_training_setting(cfg, all_gps, tmp_path):
    """Settings that decide the exported model move the fingerprint; evaluation-only ones do not."""
    from gptd3.models.gp import save_models

    paths = Paths(tmp_path)
    save_models(all_gps, paths.gp_models)

    def fp(c):
        return [j.fingerprint for j in tracking_jobs(c, paths, "mean")]

    base = fp(cfg)
    for key, value in [
        ("stage1.checkpoint_every", 3000),
        ("stage1.validation_episodes", 2),
        ("stage1.reward.k_e", 3.0),
        ("scenario.paths.circle.radius_m", 0.7),
        ("rl.backend", "sb3"),
    ]:
        assert fp(with_overrides(cfg, {key: value})) != base, key
    # the randomisation ranges decide what the randomised variant trains in, and nothing the GP-mean one reads
    rz = with_overrides(cfg, {"stage1.randomisation.wheel_gain": [0.7, 1.0]})
    assert fp(rz) == base
    randomised = [j.fingerprint for j in tracking_jobs(cfg, paths, "randomised")]
    assert [j.fingerprint for j in tracking_jobs(rz, paths, "randomised")] != randomised
    for key, value in [
        ("stage1.eval_plant_episodes", 1),
        ("stage1.workers", 1),
        ("stage1.workers", "auto"),
        ("scenario.settle_dwell_s", 4.0),
        ("evaluate.grid.n", 3),
        ("stage1.train_dynamics", "posterior"),  # which variant becomes the default, not what one produces
        ("stage1.validation.scenarios", 16),
    ]:
        assert fp(with_overrides(cfg, {key: value})) == base, key
    more = fp(
        with_overrides(cfg, {"stage1.variant_seeds": [*cfg.stage1.variant_seeds, max(cfg.stage1.variant_seeds) + 1]})
    )
    assert more[: len(base)] == base and more[-1] not in base  # adding a seed leaves the others' jobs alone
    # the variants differ in what they train in, so none shares a fingerprint with another
    every = [
        j.fingerprint for v in ("mean", "posterior", "randomised", "nominal") for j in tracking_jobs(cfg, paths, v)
    ]
    assert len(set(every)) == len(every)


def test_fingerprint_covers_the_code_training_imports(cfg, tmp_path):
    """The job's code digest covers the modules it runs and what they import, not unrelated ones."""
    from gptd3.core.codebase import REPO, import_closure

    job = _job(cfg, tmp_path, tmp_path / "gp.pt")
    files = {str(f.relative_to(REPO)) for f in import_closure(job.code_modules)}
    assert {"gptd3/envs/rewards.py", "gptd3/envs/tracking.py", "gptd3/rl/policies.py", "gptd3/rl/train.py"} <= files
    assert "gptd3/viz/recording.py" not in files and "gptd3/report/render.py" not in files


def test_parallel_jobs_do_not_depend_on_the_workers(cfg, all_gps, tmp_path):
    """The same jobs on 1 worker and on 2 (and on "auto") give the same models, bit for bit: with the batched
    learner one worker trains both seeds in one batch and two train one seed each."""
    from gptd3.models.gp import save_models

    gp_path = tmp_path / "gp.pt"
    save_models(all_gps, gp_path)
    models = {}
    for workers in (1, 2, "auto"):
        root = tmp_path / str(workers)
        jobs = [dataclasses.replace(_job(cfg, root, gp_path, name=f"p{i}"), seed=i, total_steps=300) for i in (0, 1)]
        out = run_jobs(jobs, workers=workers)
        assert [o["name"] for o in out] == ["p0", "p1"]
        models[workers] = [_weights(j.model_path) for j in jobs]
    assert not np.array_equal(models[1][0], models[1][1])
    for workers in (2, "auto"):
        for a, b in zip(models[1], models[workers], strict=True):
            torch.testing.assert_close(a, b, rtol=0, atol=0)
