"""The TD3_1 training variants: GP posterior function samples, randomised actuators and paths, the
residual law on Kanayama, and the selection rule."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.agents import parts
from gptd3.agents.jobs import selected_dynamics, selection_path
from gptd3.core.config import ConfigError, parse_config, read_params, with_overrides
from gptd3.core.io import write_json
from gptd3.core.paths import Paths
from gptd3.envs.dynamics import TrainingGPDynamics
from gptd3.evaluation.selection import ranking
from gptd3.evaluation.tracking_rollouts import rollout
from gptd3.models.predictor import FastGPPredictor, PosteriorSample
from gptd3.robot.kinematics import integrate_substeps
from gptd3.robot.scenario import sample_path

U = np.array([[[10.0, 10.0], [-30.0, 20.0], [50.0, 50.0], [0.0, 0.0], [45.0, -45.0]]])


@pytest.fixture(scope="module")
def predictor(fitted_gps):
    return FastGPPredictor(fitted_gps)


def test_posterior_samples_have_the_posterior_mean_and_spread(predictor):
    idx = np.array([0])
    mu, var = predictor.mean_var(U, idx)
    draws = np.array([PosteriorSample(predictor, np.random.default_rng(i)).mean(U, idx) for i in range(300)])
    sd = np.sqrt(var)
    # 300 draws: the sample mean is within 4 standard errors, the sample spread within 20 %
    assert np.all(np.abs(draws.mean(0) - mu) < 4 * sd / np.sqrt(300))
    assert np.allclose(draws.std(0), sd, rtol=0.2)


def test_a_posterior_sample_is_one_function(predictor):
    s = PosteriorSample(predictor, np.random.default_rng(3))
    idx = np.array([0, 1])
    u = np.array([[12.0, -7.0], [30.0, 31.0]])
    once, again = s.mean(u, idx), s.mean(u, idx)
    batched = s.mean(np.repeat(u[:, None], 3, axis=1), idx)
    assert np.array_equal(once, again)
    assert np.allclose(batched, once[:, None], atol=1e-12)
    other = PosteriorSample(predictor, np.random.default_rng(4)).mean(u, idx)
    assert not np.allclose(other, once)


def test_randomised_dynamics_scale_and_delay_the_commands(cfg, predictor):
    dyn = parts.dynamics("gp_randomised", cfg, ["follower_1"], predictor)
    assert isinstance(dyn, TrainingGPDynamics)
    rz = cfg.stage1.randomisation
    gains, delays = [], []
    for i in range(50):
        dyn.resample(np.random.default_rng(i))
        gains.append(dyn.gain.copy())
        delays.append(dyn.delay)
    gains = np.array(gains)
    assert gains.min() >= rz.wheel_gain[0] and gains.max() <= rz.wheel_gain[1]
    assert set(delays) <= set(range(rz.delay_steps[0], rz.delay_steps[1] + 1)) and len(set(delays)) > 1
    # the delay keeps the previous command's twist on for the first `delay` physics steps
    dyn.resample(np.random.default_rng(0))
    dyn.delay = 3
    dyn.reset(np.zeros((1, 3)), np.array([0]))
    u = np.array([[30.0, 30.0]])
    poses = dyn.rollout(np.zeros((1, 3)), u, np.array([0]), 20, 0.01)
    assert np.allclose(poses[0, :3], 0.0)  # at rest before the command arrives
    v, om = dyn.sample.mean(u * dyn.gain[[0]], np.array([0]))[0]
    moved = integrate_substeps(np.zeros(3), np.full(17, v), np.full(17, om), 0.01)
    assert np.allclose(poses[0, 3:], moved, atol=1e-12)


def test_training_paths_are_circles_and_lines_in_their_ranges(cfg):
    rz = cfg.stage1.randomisation
    rng = np.random.default_rng(0)
    paths = [sample_path(rz, rng) for _ in range(400)]
    kinds = [p.kind for p in paths]
    assert set(kinds) == {"circle", "line"}  # never the figure-eight
    assert abs(kinds.count("line") / 400 - rz.line_fraction) < 0.08
    for p in paths:
        if p.kind == "circle":
            assert rz.circle_radius_m[0] <= p.radius_m <= rz.circle_radius_m[1]
            speed = 2 * np.pi * p.radius_m / p.period_s
            assert rz.circle_speed_m_s[0] - 1e-12 <= speed <= rz.circle_speed_m_s[1] + 1e-12
        else:
            assert rz.line_speed_m_s[0] <= p.speed_m_s <= rz.line_speed_m_s[1]


def test_the_randomised_env_draws_a_path_per_episode_and_the_mean_env_keeps_its_own(cfg, predictor):
    robots = ["follower_1"]
    env = parts.tracking_env(cfg, parts.dynamics("gp_randomised", cfg, robots, predictor), robots,
                      path_family=cfg.stage1.randomisation)  # fmt: skip
    env.reset(seed=1)
    first = env.target.pos.copy()
    env.reset(seed=2)
    assert not np.allclose(env.target.pos, first)
    plain = parts.tracking_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots)
    plain.reset(seed=1)
    circle = plain.target.pos.copy()
    plain.reset(seed=2)
    assert np.array_equal(plain.target.pos, circle)


def test_residual_with_zero_correction_is_kanayama_and_stays_bounded(cfg, predictor):
    res = parts.residual(cfg)
    kan = parts.kanayama(cfg)
    info = {"ref_e_x": 0.02, "ref_e_y": -0.01, "ref_e_theta": 0.1, "ref_v": 0.15, "ref_omega": 0.2}
    assert np.array_equal(res.compose(info, np.zeros(2)), kan.act(None, info))
    delta = res.compose(info, np.ones(2) * 5.0) - kan.act(None, info)  # an out-of-range action is clipped
    assert np.all(delta <= cfg.stage1.residual_bound + 1e-12)

    class Zero:
        def reset(self):
            pass

        def act(self, obs, info):
            return np.zeros(2)

    robots = ["follower_1"]
    start = cfg.scenario.starts["untrained"]
    residual_env = parts.residual_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots,
                                       law=parts.residual(cfg), start=start, record=True)  # fmt: skip
    plain_env = parts.tracking_env(cfg, parts.dynamics("gp", cfg, robots, predictor), robots, start=start, record=True)
    a = rollout(residual_env, Zero(), seed=0).arrays["pose"]
    b = rollout(plain_env, kan, seed=0).arrays["pose"]
    assert np.array_equal(a, b)


def test_selection_prefers_settling_then_speed_then_the_simpler_variant():
    def row(frac, med):
        return {"settled_fraction": frac, "settling_step_median_unsettled_as_never": med}

    table = {"mean": row(0.5, 900), "posterior": row(0.75, 1500), "randomised": row(0.6, 800)}
    assert ranking(table) == ["posterior", "randomised", "mean"]
    table = {"mean": row(1.0, 900), "posterior": row(1.0, 700), "randomised": row(1.0, 800)}
    assert ranking(table) == ["posterior", "randomised", "mean"]
    table = {"mean": row(1.0, 700), "posterior": row(1.0, 700), "randomised": row(0.9, 600)}
    assert ranking(table) == ["mean", "posterior", "randomised"]


def test_variant_seeds_and_ranges_are_checked(repo):
    raw = read_params(repo / "params.yaml")
    raw.pop("profiles")
    raw["stage1"]["variant_seeds"] = [0, 99]
    with pytest.raises(ConfigError, match=r"stage1\.variant_seeds"):
        parse_config(raw)
    raw = read_params(repo / "params.yaml")
    raw.pop("profiles")
    raw["stage1"]["randomisation"]["wheel_gain"] = [1.05, 0.65]
    with pytest.raises(ConfigError, match="wheel_gain"):
        parse_config(raw)


def test_the_default_families_train_in_the_named_or_the_selected_dynamics(cfg, tmp_path):
    """A named ``stage1.train_dynamics`` is used as it is; ``select`` reads stage 03's choice for each family
    from selection.json, and says which stage writes it when it is missing."""
    paths = Paths(tmp_path)
    named = with_overrides(cfg, {"stage1.train_dynamics": "randomised"})
    assert selected_dynamics(named, paths) == selected_dynamics(named, paths, "residual") == "randomised"
    select = with_overrides(cfg, {"stage1.train_dynamics": "select"})
    with pytest.raises(FileNotFoundError, match="train_stage1"):
        selected_dynamics(select, paths)
    write_json(selection_path(paths), {"td3_1": {"chosen": "posterior"}, "td3_residual": {"chosen": "mean"}})
    assert selected_dynamics(select, paths) == "posterior"
    assert selected_dynamics(select, paths, "residual") == "mean"
