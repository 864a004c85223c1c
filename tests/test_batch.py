"""Batched evaluation: many episodes per controller call give every episode exactly what it gets alone.

On the GP backend (one ``BatchTrackingEnv``) and the noisy kinematic plant (one ``TrackingEnv`` each, in
lockstep) the per-episode metrics equal one-at-a-time rollouts exactly; on the physics plant (a scene
per episode) within float tolerance. The building blocks are checked on their own too: batch-invariant
TD3 actors, the GP mean's one-robot path, the planner's GP mean and the batched reward.
"""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import TD3

from gptd3.agents import parts
from gptd3.agents.trackers import PolicyController, ResidualController
from gptd3.control.laws import stack_infos
from gptd3.core.config import with_overrides
from gptd3.envs.rewards import StepErrors, dual_layer_reward, dual_layer_reward_batch
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.policies import DualPathTD3Policy, NumpyActor

ROBOT = "follower_1"
STARTS = [(0.0, 0.0, 0.0), (2.2, 0.1, 0.0), (1.2, 0.0, 1.0), (-0.3, 1.5, 3.1)]


@pytest.fixture(scope="module")
def predictor(all_gps):
    return FastGPPredictor(all_gps)


@pytest.fixture(scope="module")
def policy(cfg, predictor):
    """A TD3_1 (dual-path actor) with a few updates: weights that are not at their initial values."""
    env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, [ROBOT], predictor), [ROBOT])
    model = TD3(
        DualPathTD3Policy,
        env,
        policy_kwargs={"net_arch": {"pi": [32, 32], "qf": [32, 32]}},
        learning_starts=20,
        seed=0,
        device="cpu",
    )
    model.learn(60)
    return model


@pytest.fixture(scope="module")
def controllers(cfg, predictor, policy):
    light = with_overrides(cfg, {"baselines.mppi.samples": 32, "baselines.mppi.horizon_steps": 4})
    return {
        "pid": {"pid": parts.pid(cfg)},
        "kanayama": {"kanayama": parts.kanayama(cfg)},
        "mppi": {"mppi": parts.mppi(light, predictor)},
        "td3_1": {"td3_1_s0": PolicyController(policy, "td3_1_s0")},
        "td3_residual": {"td3_residual_s0": ResidualController(policy, "td3_residual_s0", cfg)},
    }


def _alone(cfg, predictor, controllers, backend, path=None):
    """The same rows as ``tracking.evaluate``, one episode at a time with :func:`tracking.rollout`."""
    rows = []
    n_eps = cfg.stage1.eval_plant_episodes if backend != "gp" else 1
    for start in STARTS:
        for family, runs in controllers.items():
            for name, ctrl in runs.items():
                for ep in range(n_eps):
                    dyn = parts.dynamics(backend, cfg, [ROBOT], predictor)
                    env = parts.tracking_env(cfg, dyn, [ROBOT], path=path, start=start, record=True)
                    episode = tracking.rollout(env, ctrl, seed=tracking.NOISE_SEED + ep)
                    m = tracking.episode_metrics(episode, cfg.scenario)
                    rows.append({"family": family, "controller": name, "start": start, "episode": ep, **m})
    return rows


def _batched(cfg, predictor, controllers, backend, path=None):
    rows = tracking.evaluate(
        cfg, controllers, predictor, starts=STARTS, backends=(backend,), path=path, keep_traces=False
    )
    key = ("family", "controller", "start", "episode")
    return {tuple(r[k] for k in key): r for r in rows}


METRICS = ("settling_step", "iae", "rmse", "reward", "final_error")


@pytest.mark.parametrize("backend,path", [("gp", None), ("gp", "figure_eight"), ("kinematic", None)])
def test_batched_episodes_equal_one_at_a_time_exactly(cfg, predictor, controllers, backend, path):
    cfg = with_overrides(cfg, {"stage1.eval_plant_episodes": 2})
    batched = _batched(cfg, predictor, controllers, backend, path)
    alone = _alone(cfg, predictor, controllers, backend, path)
    assert len(batched) == len(alone) == len(STARTS) * 5 * (1 if backend == "gp" else 2)
    for a in alone:
        b = batched[(a["family"], a["controller"], a["start"], a["episode"])]
        assert {k: b[k] for k in METRICS} == {k: a[k] for k in METRICS}, (a["family"], a["start"])
    # the comparison has teeth: the controllers and starts really differ
    assert len({a["iae"] for a in alone}) == len(alone)


def test_batched_physics_episodes_match_within_float_tolerance(cfg, predictor, controllers):
    cfg = with_overrides(cfg, {"stage1.eval_plant_episodes": 2, "plant.backend": "mujoco"})
    few = {f: controllers[f] for f in ("kanayama", "td3_1")}
    batched = _batched(cfg, predictor, few, "plant")
    for a in _alone(cfg, predictor, few, "plant"):
        b = batched[(a["family"], a["controller"], a["start"], a["episode"])]
        assert b["settling_step"] == a["settling_step"]
        np.testing.assert_allclose([b["iae"], b["reward"]], [a["iae"], a["reward"]], rtol=1e-9, atol=1e-12)


def test_numpy_actor_is_batch_invariant_and_equals_sb3(policy):
    actor = NumpyActor(policy)
    obs = np.random.default_rng(1).uniform(-3, 3, size=(257, 6)).astype(np.float32)
    batch = actor(obs)
    alone = np.concatenate([actor(o) for o in obs])
    assert np.array_equal(batch, alone)
    sb3, _ = policy.predict(obs, deterministic=True)
    np.testing.assert_allclose(batch, sb3, atol=1e-6)
    assert batch.dtype == np.float32 and np.abs(batch).max() <= 1.0


def test_gp_mean_one_robot_path_is_bitwise_the_general_path(predictor):
    rng = np.random.default_rng(2)
    u = rng.uniform(-40, 40, size=(3 * predictor.CHUNK + 5, 2))
    for r in range(len(predictor)):
        idx = np.full(len(u), r)
        fast = predictor.mean(u, idx)  # more rows than a block: the one-robot path
        general = np.concatenate([predictor.mean(u[i : i + 50], idx[i : i + 50]) for i in range(0, len(u), 50)])
        assert np.array_equal(fast, general)


def test_planning_mean_agrees_with_the_mean(predictor):
    u = np.random.default_rng(3).uniform(-40, 40, size=(300, 2))
    for r in range(len(predictor)):
        np.testing.assert_allclose(predictor.planning_mean(u, r), predictor.mean(u, np.full(300, r)), atol=1e-9)


@pytest.mark.parametrize("variant", ["literal", "dense", "distance"])
def test_batched_reward_equals_the_one_step_reward(cfg, variant):
    rc = cfg.stage1.reward.model_copy(update={"variant": variant})
    rng = np.random.default_rng(4)
    n = 200
    fields = {
        "e_d_prev": rng.uniform(0, 2 * rc.p_threshold_m, n),
        "e_d": rng.uniform(0, 2 * rc.p_threshold_m, n),
        "e_x_prev": rng.normal(size=n) * 0.1,
        "e_y_prev": rng.normal(size=n) * 0.1,
        "e_x": rng.normal(size=n) * 0.1,
        "e_y": rng.normal(size=n) * 0.1,
        "dp_follower": rng.uniform(0, 0.05, n),
        "dp_target": rng.uniform(0, 0.05, n),
        "theta": rng.uniform(-np.pi, np.pi, n),
        "u_norm": rng.uniform(0, 2 * rc.u_min_rad_s, n),
    }
    batch = dual_layer_reward_batch(fields, rc)
    alone = [dual_layer_reward(StepErrors(**{k: float(v[i]) for k, v in fields.items()}), rc)[0] for i in range(n)]
    assert batch.tolist() == alone


def test_mppi_plans_each_episode_as_alone(cfg, predictor):
    light = with_overrides(cfg, {"baselines.mppi.samples": 32, "baselines.mppi.horizon_steps": 4})
    env = parts.batch_env(cfg, parts.dynamics("gp", cfg, [ROBOT], predictor), ROBOT, STARTS)
    obs, info = env.reset()
    ctrl = parts.mppi(light, predictor)
    ctrl.reset(len(STARTS))
    batch = ctrl.act_batch(obs, info)
    for i in range(len(STARTS)):
        ctrl.reset(1)
        one = {k: (v[i : i + 1] if not isinstance(v, tuple) else v[i : i + 1]) for k, v in info.items()}
        assert np.array_equal(ctrl.act_batch(obs[i : i + 1], one), batch[i : i + 1])
    with pytest.raises(ValueError, match="reset for 1 episodes"):
        ctrl.act_batch(obs, info)


def test_stack_infos_shapes():
    infos = [{"ref_e_x": 0.1 * i, "raw_obs": np.arange(6.0) + i, "robot": ROBOT} for i in range(3)]
    s = stack_infos(infos)
    assert s["ref_e_x"].shape == (3,) and s["raw_obs"].shape == (3, 6) and s["robot"] == (ROBOT,) * 3
