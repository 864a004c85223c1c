"""Stage 01 data: counts, ranges, seeding, the measurement on the physics plant, and the kinematic protocol."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gptd3.agents import parts
from gptd3.core.config import PlantChange, with_overrides
from gptd3.robot import data
from gptd3.robot.kinematics import integrate_arc


def test_samples_shape_and_range(cfg, samples_and_test):
    samples, test = samples_and_test
    assert list(samples.columns) == list(data.SAMPLE_COLUMNS)
    counts = samples.groupby("robot").size()
    assert set(counts.index) == set(cfg.robot_names) and (counts == cfg.data.n_samples).all()
    assert samples[["u_l", "u_r"]].abs().to_numpy().max() <= cfg.data.command_limit_rad_s
    # uniform: each quadrant of the command square holds about a quarter
    q = ((samples["u_l"] > 0).astype(int) * 2 + (samples["u_r"] > 0)).value_counts(normalize=True)
    assert q.between(0.2, 0.3).all()
    assert len(test) == len(cfg.robot_names) * cfg.data.test_grid_n**2
    for _, per in test.groupby("robot"):  # every robot is measured on the whole command grid, in grid order
        np.testing.assert_array_equal(per[["u_l", "u_r"]].to_numpy(), data.command_grid(cfg.data))


def test_command_grid_is_the_cell_centres_of_the_command_square(cfg):
    """4 x 4 cells over [-40, 40]^2 rad/s are 20 rad/s wide: centres at -30, -10, 10 and 30, every pair once."""
    grid = data.command_grid(with_overrides(cfg, {"data.command_limit_rad_s": 40.0}).data, n=4)
    centres = [-30.0, -10.0, 10.0, 30.0]
    assert grid.shape == (16, 2)
    assert grid == pytest.approx(np.array([(a, b) for a in centres for b in centres]))


def test_seeded(cfg, samples_and_test):
    again = data.synthesize_samples(parts.rig(cfg))
    pd.testing.assert_frame_equal(again, samples_and_test[0])


def test_physics_samples_are_noisy_hold_measurements(cfg, samples_and_test):
    """Each sample is the second-half mean of its hold, continuing from the previous command, plus the
    configured relative sensor noise."""
    samples, _ = samples_and_test
    df = samples[samples.robot == "follower_3"]
    plant = parts.physics_plant(cfg, ["follower_3"])
    plant.reset(np.zeros((1, 3)))
    dt = cfg.scenario.dt_s
    hold = round(cfg.data.hold_s / dt)
    v = np.array([plant.measure_hold(np.array([[a, b]]), hold, dt)[0][0] for a, b in df[["u_l", "u_r"]].to_numpy()])
    ok = np.abs(v) > 0.05
    rel = (df["v_meas"].to_numpy()[ok] - v[ok]) / v[ok]
    assert np.std(rel) == pytest.approx(cfg.plant.speed_noise_frac, rel=0.25)
    assert abs(np.mean(rel)) < 0.01
    # the paper's robot reaches each command within the hold: the sample is the steady map; the
    # torque-limited robot is still accelerating from the previous command
    u = df[["u_l", "u_r"]].to_numpy()
    kin = parts.kinematic_plant(cfg, ["follower_3"]).twist(u)[0]
    assert np.abs(v - kin).max() < 0.02
    slow = parts.physics_plant(cfg, ["follower_3"], PlantChange(motors="torque_limited"))
    slow.reset(np.zeros((1, 3)))
    v_slow = np.array([slow.measure_hold(np.array([c]), 20, 0.01)[0][0] for c in u])
    assert np.abs(v_slow - kin).max() > 0.02


def test_steady_response_and_history(cfg, samples_and_test):
    _, test = samples_and_test
    df = test[test.robot == "follower_1"]
    kin_v, _ = parts.kinematic_plant(cfg, ["follower_1"]).twist(df[["u_l", "u_r"]].to_numpy())
    # the steady response is the kinematic map; on the paper's robot the measured truth is the steady response
    # within the noise, on the torque-limited one it carries the previous command's transient
    assert np.median(np.abs(df["v_steady"] - kin_v)) < 0.002
    assert np.mean((df["v_true"] - df["v_steady"]) ** 2) < df["noise_var_v"].mean()
    u = df[["u_l", "u_r"]].to_numpy()[::4]
    slow = PlantChange(motors="torque_limited")
    v_true, _, _ = data.drive(parts.rig(cfg), "follower_1", u, slow)
    v_steady, _ = data._steady(parts.rig(cfg), "follower_1", u, slow)
    assert np.mean((v_true - v_steady) ** 2) > 10 * np.mean((cfg.plant.speed_noise_frac * v_steady) ** 2)


def test_kinematic_protocol_pose_integrates_noiseless_truth(cfg):
    kcfg = with_overrides(cfg, {"plant.backend": "kinematic", "data.n_samples": 5})
    samples = data.synthesize_samples(parts.rig(kcfg))
    plant = parts.kinematic_plant(kcfg, ["follower_2"])
    df = samples[samples.robot == "follower_2"]
    pose = np.zeros(3)
    for _, row in df.iterrows():
        v, om = plant.twist(np.array([[row.u_l, row.u_r]]))
        pose = integrate_arc(pose, v[0], om[0], kcfg.data.hold_s)
        assert [row.x, row.y, row.theta] == pytest.approx(pose, abs=1e-9)


def test_test_set_noise_variance(cfg, samples_and_test):
    _, test = samples_and_test
    assert test["noise_var_v"].to_numpy() == pytest.approx(
        cfg.plant.speed_noise_frac**2 * test["v_true"].to_numpy() ** 2
    )
