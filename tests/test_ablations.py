"""The sweep's TD3_1 ablations (issue 42): the extended observation's layout, the wide dual-path actor's
independent paths, the NumPy actor against SB3's own prediction, training on the seed-batched learner, and
the sweep command's ``--ablation`` axis."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest
import torch

from gptd3.agents import parts
from gptd3.core.config import with_overrides
from gptd3.core.paths import Paths
from gptd3.envs.observations import EXTENDED_LABELS, EXTRA_LABELS, EXTRA_SCALES, ExtendedObservation, extend
from gptd3.evaluation.ablations import ABLATIONS, AblationController, ablate
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.batch_runs import train_batch
from gptd3.rl.saved import load_model
from gptd3.rl.wide import WideDualPathMLP
from gptd3.sweep import SweepError, make_settings, stage1_jobs
from gptd3.sweep import main as sweep_main


def _mean(cfg):
    return with_overrides(cfg, {"stage1.train_dynamics": "mean"})


def test_the_extended_observation_adds_each_paths_extras(smoke_cfg, all_gps):
    robots = list(smoke_cfg.stage1.train_robots)
    predictor = FastGPPredictor(all_gps)

    def env():
        return parts.tracking_env(smoke_cfg, parts.dynamics("gp", smoke_cfg, robots, predictor), robots)

    plain, wrapped = env(), ExtendedObservation(env())
    plain.reset(seed=3)
    wrapped.reset(seed=3)
    action = np.array([0.5, -0.2], dtype=np.float32)
    obs6, _, _, _, info = plain.step(action)
    obs, _, _, _, _ = wrapped.step(action)
    assert obs.shape == wrapped.observation_space.shape == (len(EXTENDED_LABELS),) == (16,)
    np.testing.assert_array_equal(obs[[0, 1, 2, 8, 9, 10]], obs6)  # the paper's errors, path by path
    extras = [info[k] / s for k, s in zip(EXTRA_LABELS, EXTRA_SCALES, strict=True)]
    np.testing.assert_allclose(obs[3:8], np.float32(extras), rtol=1e-6)
    np.testing.assert_array_equal(obs[3:8], obs[11:16])  # both paths get the same extras
    assert np.any(obs[3:8] != 0)
    # a batch's information (an array per key) gives each row what it gives alone
    batch_info = {k: np.array([info[k], 2 * info[k] + 0.1]) for k in EXTRA_LABELS}
    both = extend(np.stack([obs6, obs6]), batch_info)
    np.testing.assert_array_equal(both[0], obs)
    assert not np.array_equal(both[1], obs)


def test_the_wide_dual_path_actor_keeps_its_paths_apart():
    torch.manual_seed(0)
    mu = WideDualPathMLP([16, 16], width=16)
    x = torch.randn(5, 16)
    y = x.clone()
    y[:, 8:] += 1.0  # only the y path's inputs move
    a, b = mu(x), mu(y)
    torch.testing.assert_close(a[:, 0], b[:, 0], rtol=0, atol=0)
    assert not torch.allclose(a[:, 1], b[:, 1])
    with pytest.raises(ValueError, match="two equal halves"):
        WideDualPathMLP([8], width=11)


@pytest.mark.parametrize("name", ["observation", "mlp_actor", "mlp_actor_observation"])
def test_an_ablation_trains_on_the_batched_learner_and_acts_as_sb3_predicts(smoke_cfg, gp_root, tmp_path, name):
    cfg = _mean(with_overrides(smoke_cfg, {"stage1.total_steps": 300}))
    (setting,) = make_settings(cfg, [], [name])
    jobs = [
        dataclasses.replace(j, out_dir=tmp_path / "m", ckpt_dir=tmp_path / "c")
        for j in stage1_jobs(setting, Paths(gp_root), "a", seeds=[0, 1])
    ]
    paper = stage1_jobs(make_settings(cfg, [])[0], Paths(gp_root), "a", seeds=[0, 1])
    assert {j.fingerprint for j in jobs}.isdisjoint(j.fingerprint for j in paper)
    assert all(j.settings["ablation"] == name for j in jobs)
    train_batch(jobs)
    model = load_model(jobs[0].model_path)
    ab = ABLATIONS[name]
    width = 16 if ab.extended else 6
    assert model.observation_space.shape == (width,)
    assert (type(model.policy.actor.mu).__name__ == "Sequential") == (ab.actor == "mlp")
    ctrl = AblationController(model, "a", ab)
    obs = np.random.default_rng(0).uniform(-2, 2, (7, width)).astype(np.float32)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(ctrl.actor(obs), expected, rtol=1e-5, atol=1e-5)
    for i in range(len(obs)):  # each row of a batch exactly as alone
        np.testing.assert_array_equal(ctrl.actor(obs[i : i + 1])[0], ctrl.actor(obs)[i])


def test_ablate_leaves_the_paper_configuration_alone(smoke_cfg, gp_root):
    cfg = _mean(smoke_cfg)
    (setting,) = make_settings(cfg, [])
    jobs = stage1_jobs(setting, Paths(gp_root), "a", seeds=[0])
    assert ablate(jobs, ABLATIONS["paper"]) == jobs


def test_the_config_ablations_override_the_paper_setting(smoke_cfg, gp_root):
    cfg = _mean(smoke_cfg)
    paper, noise, dense = make_settings(cfg, [], ["paper", "noise_0.3", "dense_k_e_4"])
    assert paper.cfg == cfg
    assert noise.cfg.stage1.td3.action_noise_std == 0.3 and noise.cfg.stage1.reward == cfg.stage1.reward
    assert dense.cfg.stage1.reward.k_e == 4.0 and dense.cfg.stage1.td3 == cfg.stage1.td3
    prints = [stage1_jobs(s, Paths(gp_root), "a", seeds=[0])[0].fingerprint for s in (paper, noise, dense)]
    assert len(set(prints)) == 3
    with pytest.raises(SweepError, match="noise_0.3 sets stage1.td3.action_noise_std"):
        make_settings(cfg, [("stage1.td3.action_noise_std", [0.2])], ["noise_0.3"])


def test_sweep_ablation_axis(smoke_cfg, gp_root, capsys):
    args = ["--profile", "smoke", "--root", str(gp_root), "--runner", "local", "--workers", "1", "--no-dvc"]
    fixed = ["--set", "stage1.train_dynamics=mean"]
    rc = sweep_main(
        [
            *args,
            "--name",
            "ab",
            "--seeds",
            "0",
            "--ablation",
            "paper,mlp_actor",
            *fixed,
            "--set",
            "stage1.total_steps=200",
        ]
    )
    assert rc == 0, capsys.readouterr().err
    out = Paths(gp_root).reports / "sweeps" / "ab"
    s = json.loads((out / "summary.json").read_text())
    assert [x["ablation"] for x in s["settings"]] == ["paper", "mlp_actor"]
    assert [x["label"].split("_total")[0].split("_train")[0] for x in s["settings"]] == [
        "ablation=paper",
        "ablation=mlp_actor",
    ]
    md = (out / "summary.md").read_text()
    assert "`mlp_actor`: one MLP actor on the six errors" in md
    capsys.readouterr()
    for bad, expected in [
        (["--ablation", "no_such"], "--ablation 'no_such': expected one of paper, observation"),
        (["--ablation", "mlp_actor", "--family", "td3_residual"], "the ablations train TD3_1"),
    ]:
        assert sweep_main([*args, "--name", "bad", *bad]) == 2
        assert expected in capsys.readouterr().err
