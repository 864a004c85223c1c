"""The blind validation set and the rule that picks on it: its distribution as stated, its independence
from every test scenario, feasibility per scenario, and the bootstrap interval of a score."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.agents import parts
from gptd3.core.config import ConfigError, with_overrides
from gptd3.evaluation.metrics import settled_ci_two_way
from gptd3.evaluation.reachability import feasibility
from gptd3.evaluation.selection import select_dynamics
from gptd3.evaluation.validation import KINDS, START_KINDS, ValidationSet, draw_scenarios
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.scenario import path_positions, path_trajectory, stage1_target

TEST_SCENARIOS_MOVED = {
    "scenario.starts": {"origin": [0.3, -0.2, 1.0], "untrained": [1.9, 0.4, 0.5]},
    "scenario.paths.circle.radius_m": 0.6,
    "scenario.paths.figure_eight.period_s": 40.0,
    "evaluate.grid.n": 3,
    "evaluate.paths": ["line"],
    "stage1.train_starts.exclude_center_m": [1.9, 0.4],
}
"""Every test scenario changed: the test starts, the test paths, the start grid (and the disc training keeps
out around the untrained start)."""


class Still:
    """A controller that never moves (never settles unless it starts on the target)."""

    def reset(self):
        pass

    def act(self, obs, info):
        return np.zeros(2)


def test_the_set_has_the_stated_distribution(cfg):
    v, rz = cfg.stage1.validation, cfg.stage1.randomisation
    scen = draw_scenarios(cfg)
    assert len(scen) == v.scenarios >= 48
    cells = {(k, s): 0 for k in KINDS for s in START_KINDS}
    for sc in scen:
        cells[(sc.kind, sc.start_kind)] += 1
        p0 = path_positions(sc.path, np.zeros(1))[0]
        dist = np.hypot(sc.start[0] - p0[0], sc.start[1] - p0[1])
        lo, hi = v.near_m if sc.start_kind == "near" else v.far_m
        assert lo <= dist <= hi
        assert sc.robot in cfg.stage1.train_robots
        assert all(rz.wheel_gain[0] <= g <= rz.wheel_gain[1] for g in sc.wheel_gain)
        assert rz.delay_steps[0] <= sc.delay_steps <= rz.delay_steps[1]
        assert sc.path.clockwise == (sc.kind == "circle_right")
        assert sc.path.kind == {"circle_left": "circle", "circle_right": "circle"}.get(sc.kind, sc.kind)
    assert set(cells.values()) == {v.scenarios // len(cells)}  # equal shares: both turn directions, near and far
    assert draw_scenarios(cfg) == scen  # drawn once: the same set every time


def test_no_test_scenario_enters_the_set(cfg):
    assert draw_scenarios(with_overrides(cfg, TEST_SCENARIOS_MOVED)) == draw_scenarios(cfg)
    moved = draw_scenarios(with_overrides(cfg, {"stage1.validation.seed": cfg.stage1.validation.seed + 1}))
    assert moved != draw_scenarios(cfg)  # the comparison above can fail


def test_a_sine_turns_both_ways_about_its_axis(cfg):
    sc = next(s for s in draw_scenarios(cfg) if s.kind == "sine")
    tr = path_trajectory(cfg.scenario, sc.path)
    assert np.allclose(tr.pos[0], sc.path.center_m)
    assert tr.omega.max() > 0 > tr.omega.min()
    axis = np.array([np.cos(sc.path.heading_rad), np.sin(sc.path.heading_rad)])
    along = (tr.pos - tr.pos[0]) @ axis
    assert np.allclose(along, sc.path.speed_m_s * tr.t)


def test_feasibility_names_what_makes_a_scenario_infeasible(cfg):
    sc = cfg.scenario
    target = stage1_target(cfg.scenario)  # the test circle, 0.168 m/s
    ok = feasibility(sc, target, cfg.scenario.starts["origin"], 0.27)
    assert ok["feasible"] and ok["why"] == [] and ok["outrun_m"] <= 0
    slow = feasibility(sc, target, cfg.scenario.starts["origin"], 0.10)
    assert not slow["feasible"] and "outrun" in slow["why"] and slow["outrun_m"] > sc.settle_tol_m
    far = feasibility(sc, target, (8.0, 8.0, 0.0), 0.27)
    assert far["why"] == ["out of reach"]
    assert far["reach_bound_steps"] > sc.episode_steps - sc.settle_dwell_steps


def test_the_interval_redraws_seeds_and_scenarios():
    rng = np.random.default_rng(0)
    table = (rng.uniform(size=(3, 48)) < 0.7).astype(float)
    lo, hi = settled_ci_two_way(table, 2000)
    assert lo < table.mean() < hi
    assert settled_ci_two_way(np.ones((3, 48))) == [1.0, 1.0]
    seeds_differ = np.vstack([np.ones(48), np.zeros(48), np.ones(48)])
    lo2, hi2 = settled_ci_two_way(seeds_differ, 2000)
    assert hi2 - lo2 > 0.5  # two good seeds and one bad: the seed redraw alone spans most of [0, 1]


def test_the_set_is_a_multiple_of_eight(cfg):
    with pytest.raises(ConfigError, match=r"stage1\.validation\.scenarios: expected a multiple of 8"):
        with_overrides(cfg, {"stage1.validation.scenarios": 50})


@pytest.fixture(scope="module")
def small_set_cfg(cfg):
    return with_overrides(cfg, {"stage1.validation.scenarios": 8, "stage1.train_dynamics": "select"})


def test_changing_the_test_scenarios_leaves_the_choice_unchanged(small_set_cfg, all_gps):
    predictor = FastGPPredictor(all_gps)

    def choice(c):
        candidates = {
            "mean": {"still": Still()},
            "posterior": {"kanayama": parts.kanayama(c)},
            "randomised": {"pid": parts.pid(c)},
        }
        return select_dynamics(c, ValidationSet(c, predictor), candidates)

    before = choice(small_set_cfg)
    after = choice(with_overrides(small_set_cfg, TEST_SCENARIOS_MOVED))
    assert before == after
    assert before["chosen"] == "posterior"  # the tracking law settles where a controller that never moves cannot
    assert before["variants"]["mean"]["settled_fraction"] < before["variants"]["posterior"]["settled_fraction"]
