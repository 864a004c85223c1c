"""The true plants: the kinematic map is the physics' steady state, noise statistics, changes of the robots,
the stateful physics backend, and that the hidden builds stay hidden."""

from __future__ import annotations

import ast
from pathlib import Path

import numpy as np
import pytest

from gptd3.agents import parts
from gptd3.core.config import PlantChange, with_overrides
from gptd3.envs.dynamics import evaluated_backends
from gptd3.robot.kinematics import wheels_to_twist
from gptd3.robot.plant import NO_CHANGE, actuator_map


def test_actuator_map_values():
    u = np.array([-60.0, -25.0, -1.0, 0.0, 1.0, 1.5, 25.0, 50.0])
    w = actuator_map(u, 0.9, 1.5, 50.0)
    assert w == pytest.approx(0.9 * np.sign(u) * np.maximum(np.minimum(np.abs(u), 50) - 1.5, 0))
    assert w[2:6].tolist() == [0.0, 0.0, 0.0, 0.0]  # dead zone
    assert w[6] == pytest.approx(0.9 * 23.5)
    assert w[0] == pytest.approx(-w[-1])  # clipped, odd


def test_robots_differ_and_twist(cfg):
    plant = parts.kinematic_plant(cfg, cfg.robot_names)
    u = np.tile([[30.0, 30.0]], (len(plant), 1))
    v, om = plant.twist(u)
    assert len(set(np.round(v, 9))) == len(plant)  # five different robots
    w = plant.wheel_speeds(u)
    v2, om2 = wheels_to_twist(w[:, 0], w[:, 1], cfg.robot)
    assert v == pytest.approx(v2) and om == pytest.approx(om2)
    assert np.all(v < cfg.robot.wheel_radius_m * 30.0)  # losses only


@pytest.mark.parametrize("u", [(30.0, 30.0), (-20.0, -20.0), (40.0, 25.0)])
def test_kinematic_plant_is_the_physics_steady_state(cfg, u):
    """Held long enough, the physics robot moves at the kinematic plant's twist (within 2 %)."""
    names = ["follower_2", "follower_4"]
    kin = parts.kinematic_plant(cfg, names)
    phys = parts.physics_plant(cfg, names)
    phys.reset(np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    cmd = np.tile(u, (2, 1))
    for _ in range(4):
        phys.step(cmd, 20, 0.01)
    v, om, _ = phys.measure_hold(cmd, 20, 0.01)
    v_k, om_k = kin.twist(cmd)
    assert v == pytest.approx(v_k, rel=0.02)
    assert om == pytest.approx(om_k, rel=0.03, abs=0.02)


def test_speed_noise_is_the_configured_fraction_of_each_value(cfg):
    frac = 0.05
    plant = parts.kinematic_plant(with_overrides(cfg, {"plant.speed_noise_frac": frac}), ["follower_1"])
    rng = np.random.default_rng(1)
    v = np.full(200_000, 0.2)
    om = np.full(200_000, -3.0)
    vn, omn = plant.add_speed_noise(v, om, rng)
    assert np.mean(vn) == pytest.approx(0.2, rel=1e-3)
    assert np.std(vn) == pytest.approx(frac * 0.2, rel=0.01)
    assert np.std(omn) == pytest.approx(frac * 3.0, rel=0.01)
    assert abs(np.corrcoef(vn, omn)[0, 1]) < 0.01


def test_step_noise_and_changes(cfg):
    plant = parts.kinematic_plant(cfg, ["follower_1", "follower_2"])
    pose = np.zeros((2, 3))
    u = np.array([[30.0, 35.0], [-20.0, 10.0]])
    clean = plant.step(pose, u, 20, 0.01, None)
    noisy = plant.step(pose, u, 20, 0.01, np.random.default_rng(0))
    assert clean.shape == (2, 20, 3)
    assert 0 < np.abs(noisy - clean).max() < 0.01
    weak = parts.kinematic_plant(cfg, ["follower_1", "follower_2"], PlantChange(motor_strength=(0.7, 0.7)))
    assert weak._gain == pytest.approx(0.7 * plant._gain)  # weaker, and a wider dead zone
    assert weak._dead_zone == pytest.approx(plant._dead_zone / 0.7)
    worn = parts.kinematic_plant(cfg, ["follower_1", "follower_2"], PlantChange(tyre_radius=(0.95, 0.95)))
    assert worn.twist(u)[0] == pytest.approx(0.95 * plant.twist(u)[0])
    names = ["follower_2", "follower_3"]
    swapped = parts.kinematic_plant(cfg, names, PlantChange(mismatch=True))
    partners = [cfg.evaluate.robustness.mismatch[n] for n in names]
    assert swapped.twist(u)[0] == pytest.approx(
        parts.kinematic_plant(cfg, partners).twist(u)[0]
    )  # each drives as its partner
    assert not np.allclose(swapped.twist(u)[0], parts.kinematic_plant(cfg, names).twist(u)[0])  # and not as itself
    obs = plant.observe(clean[:, -1], np.random.default_rng(0))
    assert 0 < np.abs(obs - clean[:, -1])[:, :2].max() < 0.02


def test_physical_changes_slow_the_physics_robot(cfg):
    """A weak motor and a worn tyre lower the steady speed; payload slows the start a little (traction grows
    with the weight), the torque-limited motors a lot; neither changes the steady speed."""

    def drive(change=NO_CHANGE):
        p = parts.physics_plant(cfg, ["follower_1"], change)
        p.reset(np.zeros((1, 3)))
        xy = p.step(np.array([[40.0, 40.0]]), 100, 0.01)[0, :, :2]
        s = np.r_[0.0, np.cumsum(np.hypot(*np.diff(np.vstack([np.zeros(2), xy]), axis=0).T))]  # path length
        return s[10], s[-1] - s[50]  # distance after 0.1 s, distance over the last 0.5 s

    start, steady = drive()
    assert drive(PlantChange(motor_strength=(0.7, 0.7)))[1] == pytest.approx(0.7 * steady, rel=0.03)
    assert drive(PlantChange(tyre_radius=(0.95, 0.95)))[1] == pytest.approx(0.95 * steady, rel=0.01)
    heavy = drive(PlantChange(payload_frac=0.5))
    assert heavy[0] < start and heavy[1] == pytest.approx(steady, rel=0.01)
    slow = drive(PlantChange(motors="torque_limited"))
    assert slow[0] < 0.8 * start and slow[1] == pytest.approx(steady, rel=0.01)


def test_physics_backend_holds_state_and_resets(cfg):
    cfg = with_overrides(cfg, {"plant.backend": "mujoco"})
    dyn = parts.dynamics("plant", cfg, ["follower_1"])
    assert dyn.stateful
    idx = np.array([0])
    dyn.reset(np.zeros((1, 3)), idx)
    first = dyn.rollout(np.zeros((1, 3)), np.array([[40.0, 40.0]]), idx, 20, 0.01, None)
    second = dyn.rollout(first[:, -1], np.array([[40.0, 40.0]]), idx, 20, 0.01, None)
    # the robot accelerates during the first hold and carries its speed into the second
    assert second[0, -1, 0] - second[0, 0, 0] > first[0, -1, 0] - first[0, 0, 0]
    dyn.reset(np.zeros((1, 3)), idx)
    again = dyn.rollout(np.zeros((1, 3)), np.array([[40.0, 40.0]]), idx, 20, 0.01, None)
    assert np.array_equal(again, first)  # a reset starts at rest: the same trajectory
    with pytest.raises(ValueError, match="steps all of its robots"):
        parts.dynamics("mujoco", cfg, ["follower_1", "follower_2"]).reset(np.zeros((1, 3)), idx)
    # on the physics plant its kinematic counterpart is evaluated too; on the kinematic plant only the plant
    assert evaluated_backends(cfg.plant) == ("gp", "plant", "kinematic")
    assert evaluated_backends(with_overrides(cfg, {"plant.backend": "kinematic"}).plant) == ("gp", "plant")


HIDDEN = {
    "motor_strength",
    "torque_limit_nm",
    "wheel_friction_nm",
    "tyre_radius_scale",
    "payload_kg",
    "_gain",
    "_dead_zone",
}
ALLOWED = {"plant.py", "physics.py", "mjcf.py", "config.py"}


def test_hidden_parameters_stay_in_the_plant(repo):
    """Only gptd3/robot/plant.py and its physics core (physics.py, mjcf.py; and the config that defines them) read
    the robot builds."""
    offenders = []
    for path in sorted((repo / "gptd3").rglob("*.py")):
        if path.name in ALLOWED:
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.Attribute):
                continue
            value = node.value
            plant_robots = node.attr == "robots" and isinstance(value, ast.Attribute) and value.attr == "plant"
            if node.attr in HIDDEN or plant_robots:  # the build fields, or the `cfg.plant.robots` table
                offenders.append(f"{Path(path).relative_to(repo)}:{node.lineno} .{node.attr}")
    assert offenders == []
