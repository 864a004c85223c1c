"""GP-MPPI: it tracks in the GP model it plans on, is reproducible per episode, leaves torch's global
generator alone, its posterior-variance option plans differently, and the stages' baselines build it on the
saved GP models."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gptd3.agents import parts
from gptd3.agents.trackers import build_controllers
from gptd3.core.config import with_overrides
from gptd3.core.paths import Paths
from gptd3.evaluation.tracking_rollouts import episode_metrics, rollout
from gptd3.models.gp import save_models
from gptd3.models.predictor import FastGPPredictor


@pytest.fixture(scope="module")
def predictor(all_gps):
    return FastGPPredictor(all_gps)


def _env(cfg, predictor, start):
    dyn = parts.dynamics("gp", cfg, ["follower_1"], predictor)
    return parts.tracking_env(cfg, dyn, ["follower_1"], start=start, record=True)


def test_mppi_settles_on_the_model_it_plans_on(cfg, predictor):
    """From a training-distribution start 0.4 m off the path, it settles well inside the episode."""
    ep = rollout(_env(cfg, predictor, (1.2, 0.0, 1.0)), parts.mppi(cfg, predictor), seed=0)
    m = episode_metrics(ep, cfg.scenario)
    assert m["settling_step"] is not None and m["settling_step"] < 1500
    assert m["final_error"] < cfg.scenario.settle_tol_m


def test_mppi_is_reproducible_and_keeps_the_global_generator(cfg, predictor):
    env = _env(cfg, predictor, (0.5, -0.3, 0.0))
    ctrl = parts.mppi(cfg, predictor)
    torch.manual_seed(123)
    before = torch.random.get_rng_state()

    def actions():
        ctrl.reset()
        obs, info = env.reset(seed=0)
        out = []
        for _ in range(5):
            a = ctrl.act(obs, info)
            out.append(a)
            obs, _, _, _, info = env.step(a)
        return np.array(out)

    a, b = actions(), actions()
    assert np.array_equal(a, b) and np.abs(a).max() <= 1.0
    assert torch.equal(torch.random.get_rng_state(), before)


def test_variance_penalty_changes_the_plan(cfg, predictor):
    env = _env(cfg, predictor, (0.5, -0.3, 0.0))
    obs, info = env.reset(seed=0)
    plain = parts.mppi(cfg, predictor).act(obs, info)
    careful_cfg = with_overrides(cfg, {"baselines.mppi.variance_weight": 1e6})
    careful = parts.mppi(careful_cfg, predictor).act(obs, info)
    assert np.all(np.isfinite(careful)) and not np.allclose(plain, careful)


def test_mppi_is_evaluated_among_the_baselines_on_the_saved_gp_models(cfg, predictor, all_gps, tmp_path):
    """The stages' baselines include GP-MPPI, built from the fitted GP models alone (no trained policy), and
    it plans on those models: the same actions as a GPMPPI given them directly."""
    save_models(all_gps, Paths(tmp_path).gp_models)
    built = build_controllers(cfg, Paths(tmp_path), kinds=("baseline",))["mppi"]
    assert len(built) == 1  # one deterministic run
    registered, direct = next(iter(built.values())), parts.mppi(cfg, predictor)
    env = _env(cfg, predictor, (0.5, -0.3, 0.0))
    for ctrl in (registered, direct):
        ctrl.reset()
    obs, info = env.reset(seed=0)
    for _ in range(3):
        a = registered.act(obs, info)
        assert np.array_equal(a, direct.act(obs, info))
        obs, _, _, _, info = env.step(a)
