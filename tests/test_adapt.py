"""Adapting to a changed robot: new samples by the stage-01 protocol, a warm refit that learns the change,
the choice between refits on held-out data, and fine-tuning that starts from the trained policy."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3 import TD3

from gptd3.agents import parts
from gptd3.core.config import PlantChange, with_overrides
from gptd3.evaluation import adapt
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.policies import DualPathTD3Policy, NumpyActor


@pytest.fixture(scope="module")
def acfg(cfg):
    return with_overrides(
        cfg,
        {
            "adapt.new_samples": [0, 40, 80],
            "adapt.finetune_at": {"motor_one_0.7": [40]},
            "adapt.test_grid_n": 6,
            "adapt.refit_iterations": 40,
        },
    )


@pytest.fixture(scope="module")
def weak(acfg):
    return acfg.adapt.changes["motor_one_0.7"]


def test_collect_is_seeded_per_change_and_sees_the_change(acfg, weak):
    a = adapt.collect(acfg, "motor_one_0.7", weak)
    assert len(a) == 80 and set(a["robot"]) == {acfg.stage1.eval_robot}
    assert a.equals(adapt.collect(acfg, "motor_one_0.7", weak))
    other = adapt.collect(acfg, "tyre_-5%", acfg.adapt.changes["tyre_-5%"])
    assert not np.allclose(a[["u_l", "u_r"]], other[["u_l", "u_r"]])
    with pytest.raises(KeyError, match="no change named"):
        adapt.collect(acfg, "nope", weak)


def test_warm_refit_learns_the_weak_motor(acfg, weak, all_gps, samples_and_test):
    robot = acfg.stage1.eval_robot
    old = all_gps[robot]
    samples, _ = samples_and_test
    new = adapt.collect(acfg, "motor_one_0.7", weak)
    test = adapt.heldout(acfg, weak)
    before = adapt.heldout_error(old, test)
    cands = adapt.refit_candidates(acfg, old, samples[samples["robot"] == robot], new)
    assert set(cands) == set(adapt.REFITS)
    chosen, errors = adapt.choose(cands, test)
    assert errors[chosen]["score"] == min(e["score"] for e in errors.values())
    # the change is learned: on the weakened robot the refit on 80 new samples removes most of the old GP's
    # error and comes within 1.5x of the old GP's accuracy (200 samples) on the robot before the change
    floor = adapt.heldout_error(old, adapt.heldout(acfg, PlantChange()))
    assert before["score"] > floor["score"]
    assert errors[chosen]["score"] <= 0.25 * before["score"]
    assert errors[chosen]["score"] <= 1.5 * floor["score"]
    # and the unchanged robot's old GP is not touched
    assert adapt.heldout_error(old, test) == before


def test_refit_needs_samples(acfg, all_gps):
    with pytest.raises(ValueError, match="no samples"):
        adapt.refit(all_gps["follower_1"], np.zeros((0, 2)), np.zeros((0, 2)), acfg)


def test_finetune_starts_from_the_trained_policy(acfg, all_gps):
    robot = acfg.stage1.eval_robot

    def make_env():
        return parts.tracking_env(acfg, parts.dynamics("gp", acfg, [robot], FastGPPredictor(all_gps)), [robot])

    env = make_env()
    model = TD3(DualPathTD3Policy, env, policy_kwargs={"net_arch": {"pi": [16, 16], "qf": [16, 16]}}, seed=0)
    obs = np.random.default_rng(0).uniform(-1, 1, (20, 6)).astype(np.float32)
    before = NumpyActor(model)(obs)
    runs = adapt.finetune([model, model], make_env, [0, 300], acfg, [0, 1])
    m, (same, _) = next(runs)
    assert m == 0 and np.array_equal(NumpyActor(same)(obs), before)
    m, tuned = next(runs)
    assert m == 300 and tuned[0].num_timesteps == 300
    assert not np.array_equal(NumpyActor(tuned[0])(obs), before)
    assert not np.array_equal(NumpyActor(tuned[0])(obs), NumpyActor(tuned[1])(obs))  # each seed its own run
    assert np.array_equal(NumpyActor(model)(obs), before)  # the original is left alone


def test_budgets_must_start_at_zero_and_increase(cfg):
    from gptd3.core.config import ConfigError, parse_config, read_params

    raw = read_params("params.yaml")
    raw.pop("profiles")
    for bad in ([25, 50], [0, 50, 25], [0, 25, 25]):
        raw["adapt"]["new_samples"] = bad
        with pytest.raises(ConfigError, match=r"adapt.new_samples: expected increasing distinct budgets starting at 0"):
            parse_config(raw)
    assert isinstance(cfg.adapt.changes["combined"], PlantChange)


def _cond(origin: float, untrained: float, med_o: int | None, med_u: int | None) -> dict:
    return {
        "origin": {"settled_fraction": origin, "settling_step_median": med_o},
        "untrained": {"settled_fraction": untrained, "settling_step_median": med_u},
    }


def test_recovery_picks_the_cheapest_budget_that_meets_the_criterion():
    """Fewest samples first, then fewest steps; 95 % from both starts and medians within 1.2x; N > 100 and
    M > 5000 are outside the question; MPPI counts as recovered from the N after which it always settles."""
    metrics = {
        "finetune_steps": [0, 2000, 5000],
        "unchanged_td3_1": {"origin": 1000, "untrained": 500},
        "controllers": {
            "weak": {
                "td3_1": {"0": _cond(0.5, 0.5, 1300, 700)},
                "td3_1_m2000": {"25": _cond(0.9, 1.0, 1100, 550), "100": _cond(1.0, 1.0, 1150, 590)},
                "td3_1_m5000": {"25": _cond(1.0, 1.0, 1250, 560), "200": _cond(1.0, 1.0, 1000, 500)},
                "mppi": {
                    "0": _cond(0.0, 0.0, None, None),
                    "25": _cond(1.0, 1.0, 900, 400),
                    "50": _cond(1.0, 0.5, 900, 400),
                    "100": _cond(1.0, 1.0, 900, 400),
                    "200": _cond(0.95, 1.0, 900, 400),
                },
            }
        },
    }
    r = adapt.recovery(metrics, "weak")
    assert {(g["n"], g["m"]) for g in r["grid"]} == {(25, 2000), (100, 2000), (25, 5000)}  # N = 200 is out
    assert (r["first"]["n"], r["first"]["m"]) == (100, 2000)  # (25, 5000) settles but 1.25x slower
    assert r["first"]["median_over_unchanged"]["origin"] == pytest.approx(1.15)
    assert r["unadapted"] == {"origin": 0.5, "untrained": 0.5}
    p = adapt.planner_recovery(metrics, "weak")
    assert p["first"] == 100 and p["settled"][50] == {"origin": 1.0, "untrained": 0.5}
    metrics["controllers"]["weak"]["mppi"]["200"] = _cond(0.9, 1.0, 900, 400)
    assert adapt.planner_recovery(metrics, "weak")["first"] is None


def test_the_stage_names_a_missing_input_before_it_writes_anything(tmp_path, cfg):
    from gptd3.core.paths import Paths
    from gptd3.stages import adapt as stage

    with pytest.raises(FileNotFoundError, match=r"samples.*python -m gptd3.run synthesize"):
        stage.run(cfg, Paths(tmp_path))
    assert not (tmp_path / "models").exists()
