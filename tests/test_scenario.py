"""Leader paths, slot targets and the physical settling bound."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.scenario import leader_trajectory, settling_bound_steps, slot_trajectory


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
