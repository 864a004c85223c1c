"""Leader paths, slot targets and the physical settling bound."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.core.config import with_overrides
from gptd3.robot.scenario import leader_trajectory, settling_bound_steps, slot_trajectory

DESIGN = {
    "scenario.dt_s": 0.01,
    "scenario.control_every": 20,
    "scenario.episode_steps": 3000,
    "scenario.path": "circle",
    "scenario.paths.circle": {
        "kind": "circle",
        "center_m": [0.8, 0.8],
        "radius_m": 0.8,
        "period_s": 30.0,
        "heading_rad": 0.0,
        "speed_m_s": 0.0,
    },
    "scenario.paths.line": {
        "kind": "line",
        "center_m": [0.8, 0.0],
        "radius_m": 0.0,
        "period_s": 30.0,
        "heading_rad": 0.785398,
        "speed_m_s": 0.168,
    },
    "scenario.paths.figure_eight": {
        "kind": "figure_eight",
        "center_m": [0.8, 0.8],
        "radius_m": 0.8,
        "period_s": 30.0,
        "heading_rad": 0.0,
        "speed_m_s": 0.0,
    },
    "robot.wheel_radius_m": 0.0075,
    "robot.wheel_limit_rad_s": 50.0,
}
"""The scenario the hand-computed values below describe (a 0.8 m circle lapped in 30 s from its bottom, a
0.168 m/s line, a figure-eight, a 0.375 m/s robot), set here so that they hold whatever params.yaml says."""


@pytest.fixture()
def cfg(cfg):
    return with_overrides(cfg, DESIGN)


def test_circle_matches_design(cfg):
    tr = leader_trajectory(cfg.scenario)
    assert tr.pos[0] == pytest.approx([0.8, 0.0])
    assert tr.heading[0] == pytest.approx(0.0, abs=1e-6)  # heading +x
    assert tr.pos[-1] == pytest.approx([0.8, 0.0], abs=1e-9)  # one lap in 30 s
    assert np.median(tr.speed) == pytest.approx(2 * np.pi * 0.8 / 30.0, rel=1e-5)  # 0.168 m/s
    assert np.median(tr.omega) == pytest.approx(2 * np.pi / 30.0, rel=1e-4)  # counter-clockwise
    assert tr.pos[750] == pytest.approx([1.6, 0.8], abs=1e-9)  # a quarter lap: rightmost point


def test_other_paths(cfg):
    line = leader_trajectory(cfg.scenario, "line")
    assert np.diff(line.heading).max() == pytest.approx(0.0, abs=1e-9)
    assert line.speed == pytest.approx(0.168)
    eight = leader_trajectory(cfg.scenario, "figure_eight")
    assert eight.pos[0] == pytest.approx([0.8, 0.8])
    assert eight.pos[1500] == pytest.approx([0.8, 0.8], abs=1e-9)  # back through the centre at half period
    assert eight.speed.max() < cfg.robot.v_max_m_s  # reachable


def test_slot_offset(cfg):
    leader = leader_trajectory(cfg.scenario)
    slot = slot_trajectory(leader, (-0.15, 0.10), cfg.scenario.dt_s)
    # at t = 0 the leader heads +x: behind = -x, left = +y
    assert slot.pos[0] == pytest.approx([0.65, 0.10])
    # a left slot on a counter-clockwise circle lies inside it: smaller radius, same turn rate
    r = np.linalg.norm(slot.pos - np.array([0.8, 0.8]), axis=1)
    assert r == pytest.approx(np.full_like(r, np.hypot(0.7, 0.15)), rel=1e-9)
    assert np.median(slot.omega) == pytest.approx(2 * np.pi / 30.0, rel=1e-4)


def test_settling_bound(cfg):
    tr = leader_trajectory(cfg.scenario)
    v = cfg.robot.v_max_m_s
    k = settling_bound_steps(tr, (0.0, 0.0, 0.0), v)
    assert np.linalg.norm(tr.pos[k]) <= v * tr.t[k]
    assert np.linalg.norm(tr.pos[k - 1]) > v * tr.t[k - 1]
    assert k == 367  # 0.8 m away, target running ahead at 0.168 m/s, top speed 0.375 m/s
    assert settling_bound_steps(tr, (0.8, 0.0, 0.0), v) == 0
    slow = cfg.robot.model_copy(update={"wheel_limit_rad_s": 1.0})
    assert settling_bound_steps(tr, (5.0, 5.0, 0.0), slow.v_max_m_s) == tr.steps + 1  # never within reach


def test_clockwise_circles(cfg):
    """A clockwise circle starts at the bottom heading -x and turns right at the same speed; the
    randomised family draws its direction with one extra number only when clockwise_fraction > 0, so a
    family without clockwise circles draws exactly the paths it drew before the option existed."""
    from gptd3.robot.scenario import path_trajectory, sample_path

    ccw = cfg.scenario.paths["circle"]
    cw = ccw.model_copy(update={"clockwise": True})
    a, b = path_trajectory(cfg.scenario, ccw), path_trajectory(cfg.scenario, cw)
    np.testing.assert_allclose(a.pos[0], b.pos[0])
    assert np.cos(b.heading[1]) < -0.99 and np.all(b.omega[1:-1] < 0) and np.all(a.omega[1:-1] > 0)
    np.testing.assert_allclose(a.speed, b.speed, rtol=1e-9)

    rz0 = cfg.stage1.randomisation.model_copy(update={"line_fraction": 0.0, "clockwise_fraction": 0.0})
    rz1 = rz0.model_copy(update={"clockwise_fraction": 1.0})
    g0, g1 = np.random.default_rng(3), np.random.default_rng(3)
    p0, p1 = sample_path(rz0, g0), sample_path(rz1, g1)
    assert not p0.clockwise and p1.clockwise
    assert (p0.center_m, p0.radius_m, p0.period_s) == (p1.center_m, p1.radius_m, p1.period_s)
    g0.uniform()  # the one draw the direction took
    assert g0.bit_generator.state == g1.bit_generator.state
