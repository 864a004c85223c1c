"""TrackingEnv: Gymnasium contract, action path, episode length, starts and backends."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from gptd3.agents import parts
from gptd3.core.config import with_overrides
from gptd3.envs.tracking import ErrorTracker, sample_start
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.kinematics import to_robot_frame


@pytest.fixture(scope="module")
def predictor(all_gps):
    return FastGPPredictor(all_gps)


@pytest.fixture()
def env(cfg, predictor):
    robots = list(cfg.stage1.train_robots)
    return parts.tracking_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots, record=True)


def test_check_env(cfg, predictor):
    for backend in ("gp", "mujoco", "kinematic", "nominal"):
        e = parts.tracking_env(cfg, parts.dynamics(backend, cfg, ["follower_1"], predictor), ["follower_1"])
        check_env(e, skip_render_check=True)


def test_action_scaling_and_mixing(cfg, predictor):
    cfg = with_overrides(
        cfg, {"stage1.action_range": 40.0, "robot.wheel_limit_rad_s": 50.0, "scenario.control_every": 20}
    )
    env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, ["follower_1"], predictor), ["follower_1"], record=True)
    env.reset(seed=0)
    _, _, terminated, truncated, info = env.step(np.array([0.5, 0.25]))
    # (u_x, u_y) = 40 * a = (20, 10) -> u_l = 10, u_r = 30
    assert (info["u_l"], info["u_r"]) == (pytest.approx(10.0), pytest.approx(30.0))
    _, _, _, _, info = env.step(np.array([1.0, 1.0]))  # (40, 40) -> (0, 80) clipped to 50
    assert (info["u_l"], info["u_r"]) == (pytest.approx(0.0), pytest.approx(50.0))
    assert info["k"] == 40 and not terminated and not truncated


def test_episode_is_truncated_not_terminated(cfg, predictor):
    """600 physics steps at one control step per 20 are 30 control steps, then the episode is truncated."""
    cfg = with_overrides(cfg, {"scenario.episode_steps": 600, "scenario.control_every": 20})
    robots = list(cfg.stage1.train_robots)
    env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots, record=True)
    env.reset(seed=1)
    n, done = 0, False
    while not done:
        _, _, terminated, truncated, _ = env.step(env.action_space.sample())
        assert not terminated
        n += 1
        done = truncated
    assert n == 30
    arr = env.trace.arrays()
    assert arr["pose"].shape == (601, 3)
    assert arr["reward"].shape == (30,)


def test_observation_is_normalised_errors(cfg, env):
    obs, info = env.reset(seed=2, options={"start": (0.0, 0.0, 0.0), "robot": "follower_2"})
    assert info["robot"] == "follower_2"
    e = to_robot_frame(np.zeros(3), env.target.pos[0])
    sc = cfg.stage1.observation
    assert obs == pytest.approx(
        np.array(
            [e[0] / sc.error_scale_m, e[0] / sc.sum_scale_m, 0.0, e[1] / sc.error_scale_m, e[1] / sc.sum_scale_m, 0.0]
        ),
        rel=1e-5,
    )
    obs2, _, _, _, info2 = env.step(np.zeros(2))  # standing still: the target moves away
    raw = info2["raw_obs"]
    assert raw[1] == pytest.approx(e[0] + raw[0])  # running sum
    assert raw[2] == pytest.approx(raw[0] - e[0])  # one-step change


def test_tracker_batch(cfg):
    t = ErrorTracker(cfg.stage1.observation, batch=3)
    poses = np.zeros((3, 3))
    raw = t.update(poses, np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]))
    assert raw[:, 0].tolist() == [1.0, 0.0, 1.0] and raw[:, 3].tolist() == [0.0, 1.0, 1.0]
    assert t.normalise(raw * 1e6).max() == cfg.stage1.observation.clip


def test_training_starts_avoid_the_untrained_start(cfg):
    rng = np.random.default_rng(0)
    d = cfg.stage1.train_starts
    starts = np.array([sample_start(d, rng) for _ in range(3000)])
    x, y = cfg.scenario.starts["untrained"][:2]
    assert d.exclude_radius_m > 0
    assert np.hypot(starts[:, 0] - x, starts[:, 1] - y).min() > d.exclude_radius_m
    assert d.x_range_m[0] <= starts[:, 0].min() and starts[:, 0].max() <= d.x_range_m[1]
    assert d.y_range_m[0] <= starts[:, 1].min() and starts[:, 1].max() <= d.y_range_m[1]


def test_gp_backend_is_deterministic_plant_is_noisy(cfg, predictor):
    def run(backend, seed):
        e = parts.tracking_env(
            cfg,
            parts.dynamics(backend, cfg, ["follower_1"], predictor),
            ["follower_1"],
            start=(0.0, 0.0, 0.0),
            record=True,
        )
        e.reset(seed=seed)
        for _ in range(10):
            e.step(np.array([0.6, 0.1]))
        return e.trace.arrays()["pose"]

    assert np.array_equal(run("gp", 0), run("gp", 1))
    for plant in ("mujoco", "kinematic"):
        a, b = run(plant, 0), run(plant, 1)
        assert np.array_equal(a, run(plant, 0))  # same seed, same trajectory
        # the 3 % set-point noise reaches the wheels within the stiff servo's few milliseconds, so over 2 s two
        # noise draws part by a few centimetres, not more
        assert not np.array_equal(a, b) and np.abs(a - b).max() < 0.1
    # the GP model and the physics it was fitted to drive the same way, if not the same distance (the GP's
    # error against the physics is measured in gp.json: the random-command protocol biases it low)
    gp_move, phys_move = (run(b, 0)[-1, :2] - run(b, 0)[0, :2] for b in ("gp", "mujoco"))
    assert np.dot(gp_move, phys_move) / np.linalg.norm(gp_move) / np.linalg.norm(phys_move) > 0.95


def test_unknown_robot_or_backend(cfg, predictor):
    with pytest.raises(ValueError, match="not in the dynamics backend"):
        parts.tracking_env(cfg, parts.dynamics("gp", cfg, ["follower_1"], predictor), ["follower_2"])
    with pytest.raises(
        ValueError, match="backend: expected one of gp, gp_posterior, gp_randomised, plant, mujoco, kinematic, nominal"
    ):
        parts.dynamics("webots", cfg, ["follower_1"])
