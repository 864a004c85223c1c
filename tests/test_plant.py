"""The true plant: actuator map, noise statistics, and that its hidden parameters stay hidden."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from gptd3.kinematics import wheels_to_twist
from gptd3.plant import TruePlant, actuator_map


def test_actuator_map_values():
    u = np.array([-60.0, -25.0, -1.0, 0.0, 1.0, 1.5, 25.0, 50.0])
    w = actuator_map(u, 0.9, 1.5, 0.1, 50.0)
    expect = (
        0.9 * np.sign(u) * np.maximum(np.minimum(np.abs(u), 50) - 1.5, 0) * (1 - 0.1 * np.minimum(np.abs(u), 50) / 50)
    )
    assert w == pytest.approx(expect)
    assert w[2:6].tolist() == [0.0, 0.0, 0.0, 0.0]  # dead zone
    assert w[6] == pytest.approx(0.9 * 23.5 * 0.95)
    assert w[0] == pytest.approx(-w[-1])  # clipped, odd


def test_robots_differ_and_twist(cfg):
    plant = TruePlant(cfg, cfg.robot_names)
    u = np.tile([[30.0, 30.0]], (len(plant), 1))
    v, om = plant.twist(u)
    assert len(set(np.round(v, 9))) == len(plant)  # five different robots
    w = plant.wheel_speeds(u)
    v2, om2 = wheels_to_twist(w[:, 0], w[:, 1], cfg.robot)
    assert v == pytest.approx(v2) and om == pytest.approx(om2)
    assert np.all(v < cfg.robot.wheel_radius_m * 30.0)  # losses only


def test_speed_noise_is_three_percent(cfg):
    plant = TruePlant(cfg, ["follower_1"])
    rng = np.random.default_rng(1)
    v = np.full(200_000, 0.2)
    om = np.full(200_000, -3.0)
    vn, omn = plant.add_speed_noise(v, om, rng)
    assert np.mean(vn) == pytest.approx(0.2, rel=1e-3)
    assert np.std(vn) == pytest.approx(0.03 * 0.2, rel=0.01)
    assert np.std(omn) == pytest.approx(0.03 * 3.0, rel=0.01)
    assert abs(np.corrcoef(vn, omn)[0, 1]) < 0.01


def test_step_noise_and_overrides(cfg):
    plant = TruePlant(cfg, ["follower_1", "follower_2"])
    pose = np.zeros((2, 3))
    u = np.array([[30.0, 35.0], [-20.0, 10.0]])
    clean = plant.step(pose, u, 20, 0.01, None)
    noisy = plant.step(pose, u, 20, 0.01, np.random.default_rng(0))
    assert clean.shape == (2, 20, 3)
    assert 0 < np.abs(noisy - clean).max() < 0.01
    weak = TruePlant(cfg, ["follower_1", "follower_2"], gain_scale=0.7)
    assert weak.twist(u)[0] == pytest.approx(0.7 * plant.twist(u)[0])
    swapped = TruePlant(cfg, ["follower_1", "follower_2"], actuators_of=["follower_2", "follower_1"])
    assert swapped.twist(u[::-1])[0] == pytest.approx(plant.twist(u)[0][::-1])
    obs = plant.observe(clean[:, -1], np.random.default_rng(0))
    assert 0 < np.abs(obs - clean[:, -1])[:, :2].max() < 0.02


HIDDEN = {"gain", "dead_zone_rad_s", "sag", "_gain", "_dead_zone", "_sag"}
ALLOWED = {"plant.py", "config.py"}


def test_hidden_parameters_stay_in_the_plant(repo):
    """Only gptd3/plant.py (and the config that defines them) reads the actuator parameters."""
    offenders = []
    for path in sorted((repo / "gptd3").rglob("*.py")):
        if path.name in ALLOWED:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Attribute):
                continue
            value = node.value
            plant_robots = node.attr == "robots" and isinstance(value, ast.Attribute) and value.attr == "plant"
            if node.attr in HIDDEN or plant_robots:  # the actuator fields, or the `cfg.plant.robots` table
                offenders.append(f"{Path(path).relative_to(repo)}:{node.lineno} .{node.attr}")
    assert offenders == []
