"""The state-aware GP (``gp.inputs: command_and_twist``): its data, its fast predictor, the backends and
the planner that carry the twist, and the stage-07 measurements on a robot with a known lag."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gptd3.agents import parts
from gptd3.core.config import ConfigError, with_overrides
from gptd3.envs.dynamics import GPDynamics, TrainingGPDynamics, hold_twist
from gptd3.evaluation import adapt
from gptd3.evaluation import state_gp as sg
from gptd3.evaluation.reachability import held_twist
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot import data

LAG = 0.6
"""The synthetic robot's twist keeps this share of the previous period's twist (a first-order lag)."""
GAIN = np.array([[0.0075 / 2, 0.0075 / 2], [-0.0075 / 0.052, 0.0075 / 0.052]])
"""Wheel speeds -> (v, omega) of the Khepera geometry."""


def lagged_sequence(u: np.ndarray, noise: float, rng) -> pd.DataFrame:
    """One robot driven through commands ``u`` from rest: twist_k = LAG twist_{k-1} + (1 - LAG) GAIN u_k."""
    vw = np.zeros((len(u), 2))
    prev = np.zeros(2)
    for k, uk in enumerate(u):
        prev = vw[k] = LAG * prev + (1 - LAG) * GAIN @ uk
    meas = vw * (1 + noise * rng.standard_normal(vw.shape))
    return pd.DataFrame(
        {
            "robot": "follower_1",
            "u_l": u[:, 0],
            "u_r": u[:, 1],
            "v_prev": data.previous(meas[:, 0]),
            "omega_prev": data.previous(meas[:, 1]),
            "v_meas": meas[:, 0],
            "omega_meas": meas[:, 1],
            "v_true": vw[:, 0],
            "omega_true": vw[:, 1],
            "noise_var_v": (noise * vw[:, 0]) ** 2,
            "noise_var_omega": (noise * vw[:, 1]) ** 2,
        }
    )


@pytest.fixture(scope="module")
def lagged(cfg):
    """Both GPs of a lagged robot fitted on 150 noisy samples, and a noise-free held-out sequence."""
    rng = np.random.default_rng(0)
    train = lagged_sequence(rng.uniform(-40, 40, (150, 2)), 0.03, rng)
    test = lagged_sequence(rng.uniform(-40, 40, (300, 2)), 0.0, rng)
    test = test.assign(noise_var_v=(0.03 * test.v_true) ** 2, noise_var_omega=(0.03 * test.omega_true) ** 2)
    models = {}
    for inputs in sg.INPUTS:
        g = cfg.gp.model_copy(update={"inputs": inputs, "iterations": 120})
        models[inputs], _ = gp_mod.fit_all(train, g, ["follower_1"])
    return models, test


def test_the_samples_carry_the_previous_measurement_in_driving_order(smoke_cfg):
    s = data.robot_samples(parts.rig(smoke_cfg), "follower_1", np.random.default_rng(1), n=6)
    assert s["v_prev"].iloc[0] == 0.0 and s["omega_prev"].iloc[0] == 0.0  # from rest
    np.testing.assert_array_equal(s["v_prev"].to_numpy()[1:], s["v_meas"].to_numpy()[:-1])
    np.testing.assert_array_equal(s["omega_prev"].to_numpy()[1:], s["omega_meas"].to_numpy()[:-1])
    assert list(s.columns) == list(data.SAMPLE_COLUMNS)


def test_the_state_aware_gp_predicts_a_lag_the_static_one_cannot(lagged):
    models, test = lagged
    err = {i: sg.one_step_error(m, test, 200, 0)["follower_1"] for i, m in models.items()}
    for o in ("v", "omega"):
        assert err["command_and_twist"][o]["mse"] < 0.1 * err["command"][o]["mse"], o
        lo, hi = err["command"][o]["mse_ci95"]
        assert lo <= err["command"][o]["mse"] <= hi


def test_fast_predictor_of_four_inputs_matches_gpytorch(lagged):
    fg = lagged[0]["command_and_twist"]["follower_1"]
    fast = FastGPPredictor({"follower_1": fg})
    assert fast.inputs == "command_and_twist" and fast.n_inputs == 4
    rng = np.random.default_rng(5)
    q = np.c_[rng.uniform(-40, 40, (400, 2)), rng.uniform(-0.3, 0.3, 400), rng.uniform(-10, 10, 400)]
    ref = fg.predict_mean(q)
    np.testing.assert_allclose(fast.mean(q[None], np.array([0]))[0], ref, rtol=1e-8, atol=1e-12)
    np.testing.assert_allclose(fast.planning_mean(q, 0), ref, atol=1e-9)
    one_robot = fast.mean(q, np.zeros(len(q), dtype=int))  # the blocked one-robot path
    general = np.concatenate([fast.mean(q[i : i + 50], np.zeros(50, dtype=int)) for i in range(0, len(q), 50)])
    assert np.array_equal(one_robot, general)
    np.testing.assert_allclose(one_robot, ref, rtol=1e-8, atol=1e-12)


def test_a_saved_state_aware_gp_loads_with_its_inputs(lagged, tmp_path):
    models = lagged[0]["command_and_twist"]
    gp_mod.save_models(models, tmp_path / "gp.pt")
    back = gp_mod.load_models(tmp_path / "gp.pt", ["follower_1"])["follower_1"]
    assert back.columns == ("u_l", "u_r", "v_prev", "omega_prev")
    assert set(back.hyperparameters()["v"]["lengthscale"]) == set(back.columns)


def test_the_held_command_converges_to_the_lag_s_steady_state(lagged):
    models = lagged[0]
    fast = FastGPPredictor(models["command_and_twist"])
    static = FastGPPredictor(models["command"])
    u = np.array([[20.0, 20.0], [10.0, -10.0], [30.0, 5.0]])
    mean = lambda q: fast.mean(q, np.zeros(len(q), dtype=int))  # noqa: E731
    steady = held_twist(mean, u, twist_input=True)
    np.testing.assert_allclose(mean(np.c_[u, steady]), steady, atol=1e-8)  # a fixed point of the GP
    truth = u @ GAIN.T
    # near the true steady state: within 5 % of each output's range (0.3 m/s, 11.5 rad/s at +-40 rad/s) ...
    assert np.all(np.abs(steady - truth) <= [0.015, 0.6])
    # ... where the static GP, which averages over the previous twists of its samples, is far off
    one_period = held_twist(lambda q: static.mean(q, np.zeros(len(q), dtype=int)), u, twist_input=False)
    assert np.abs(steady - truth).sum() < np.abs(one_period - truth).sum() / 3


def test_the_gp_backend_carries_the_twist_from_period_to_period(lagged):
    fast = FastGPPredictor(lagged[0]["command_and_twist"])
    dyn = GPDynamics(fast, ["follower_1"])
    u = np.array([[30.0, 30.0]])
    with pytest.raises(RuntimeError, match="reset"):
        dyn.rollout(np.zeros((1, 3)), u, np.array([0]), 20, 0.01)
    dyn.reset(np.zeros((1, 3)), np.array([0]))
    speeds = []
    for _ in range(6):
        poses = dyn.rollout(np.zeros((1, 3)), u, np.array([0]), 20, 0.01)
        speeds.append(dyn.measure_twist(poses, 0.01)[0, 0])
        np.testing.assert_allclose(hold_twist(poses, 0.01), dyn.measure_twist(poses, 0.01), rtol=1e-9)
    assert speeds[0] < 0.6 * speeds[-1]  # the lag: the first period from rest is slow
    assert np.all(np.diff(speeds) > 0)
    lag = (GAIN @ u[0])[0] * (1 - LAG ** np.arange(1, 7))  # the true robot from rest
    assert np.all(np.abs(np.array(speeds) - lag) < 0.015)


def test_training_dynamics_of_a_state_aware_gp_carry_the_sample_s_twist(lagged):
    fast = FastGPPredictor(lagged[0]["command_and_twist"])
    dyn = TrainingGPDynamics(fast, ["follower_1"])
    dyn.resample(np.random.default_rng(0))
    dyn.reset(np.zeros((1, 3)), np.array([0]))
    first = dyn.rollout(np.zeros((1, 3)), np.array([[30.0, 30.0]]), np.array([0]), 20, 0.01)
    second = dyn.rollout(np.zeros((1, 3)), np.array([[30.0, 30.0]]), np.array([0]), 20, 0.01)
    assert second[0, -1, 0] > first[0, -1, 0]  # from the same pose, a moving robot goes further


def test_the_measured_twist_draws_nothing_from_the_episode_s_generator(cfg, monkeypatch):
    def run(noise_free: bool):
        dyn = parts.dynamics("kinematic", cfg, [cfg.stage1.eval_robot])
        if noise_free:
            monkeypatch.setattr(dyn, "measure_twist", lambda poses, dt, rng: hold_twist(poses, dt))
        env = parts.tracking_env(cfg, dyn, [cfg.stage1.eval_robot], start=(0.2, 0.1, 0.3))
        obs, info = env.reset(seed=7)
        out = [obs]
        for _ in range(5):
            obs, _, _, _, info = env.step(np.array([0.5, 0.2]))
            out.append(obs)
        return np.array(out), info

    noisy, info = run(False)
    clean, info_clean = run(True)
    assert np.array_equal(noisy, clean)  # the pose noise is the same draw
    assert info["v_meas"] != info_clean["v_meas"]  # and the twist has sensor noise of its own
    assert abs(info["v_meas"] / info_clean["v_meas"] - 1) < 5 * cfg.plant.speed_noise_frac


def test_mppi_on_a_state_aware_gp_plans_from_the_measured_twist(cfg, lagged):
    fast = FastGPPredictor(lagged[0]["command_and_twist"])
    robot = "follower_1"
    light = with_overrides(cfg, {"baselines.mppi.samples": 32, "baselines.mppi.horizon_steps": 4})
    ctrl = parts.mppi(light, fast)
    assert ctrl.twist_state and ctrl.mppi.nx == 8
    starts = [(0.0, 0.0, 0.0), (0.5, -0.2, 1.0)]
    env = parts.batch_env(cfg, parts.dynamics("gp", cfg, [robot], fast), robot, starts)
    obs, info = env.reset()
    assert np.array_equal(info["v_meas"], np.zeros(2))
    ctrl.reset(2)
    obs, _, _, info = env.step(ctrl.act_batch(obs, info))
    moving = info["v_meas"].copy()
    assert np.all(moving != 0.0)
    batch = ctrl.act_batch(obs, info)
    ctrl.reset(2)
    ctrl.act_batch(obs, info | {"v_meas": np.zeros(2), "omega_meas": np.zeros(2)})
    at_rest = ctrl.act_batch(obs, info | {"v_meas": np.zeros(2), "omega_meas": np.zeros(2)})
    assert not np.array_equal(batch, at_rest)  # the twist is part of the plan's start


def test_adapt_refits_a_state_aware_gp_on_its_own_inputs(cfg, lagged):
    old = lagged[0]["command_and_twist"]["follower_1"]
    rng = np.random.default_rng(3)
    new = lagged_sequence(rng.uniform(-40, 40, (20, 2)), 0.03, rng)
    light = with_overrides(cfg, {"adapt.refit_iterations": 5, "adapt.keep_old": 10})
    fits = adapt.refit_candidates(light, old, new, new)
    assert {f.inputs for f in fits.values()} == {"command_and_twist"}
    assert set(adapt.heldout_error(fits["windowed"], new)) == {"rmse_v", "rmse_omega", "score"}


def test_state_gp_td3_motors_must_be_compared_motors(cfg):
    with pytest.raises(ConfigError, match="state_gp.td3_motors: expected motor models of state_gp.motors"):
        with_overrides(cfg, {"state_gp.motors": ["webots"], "state_gp.td3_motors": ["torque_limited"]})


@pytest.mark.parametrize("backend", ["gp", "gp_posterior"])
def test_seed_batched_environments_carry_the_state_aware_twist(cfg, lagged, tmp_path, backend, steps_as_alone):
    """Stage 07 trains TD3_1 in the state-aware GP: stepped as one batch, each seed's environment feeds its own
    previous twist to its GP query, as alone."""
    path = tmp_path / "gp.pt"
    gp_mod.save_models(lagged[0]["command_and_twist"], path)
    factory = parts.tracking_factories(cfg, str(path), backend, ("follower_1",))[0]
    assert factory().dyn.twist_input
    steps_as_alone(factory, [5, 2])
