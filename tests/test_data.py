"""Stage 01 data: counts, ranges, seeding, and that the pose integrates the noiseless truth."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gptd3 import data
from gptd3.kinematics import integrate_arc
from gptd3.plant import TruePlant


def test_samples_shape_and_range(cfg, samples_and_test):
    samples, test = samples_and_test
    assert list(samples.columns) == list(data.SAMPLE_COLUMNS)
    counts = samples.groupby("robot").size()
    assert set(counts.index) == set(cfg.robot_names) and (counts == 200).all()
    assert samples[["u_l", "u_r"]].abs().to_numpy().max() <= 50.0
    # uniform: each quadrant of the command square holds about a quarter
    q = ((samples["u_l"] > 0).astype(int) * 2 + (samples["u_r"] > 0)).value_counts(normalize=True)
    assert q.between(0.2, 0.3).all()
    assert len(test) == len(cfg.robot_names) * cfg.data.test_grid_n**2
    assert cfg.data.test_grid_n**2 >= 1000


def test_seeded(cfg, samples_and_test):
    again = data.synthesize_samples(cfg)
    pd.testing.assert_frame_equal(again, samples_and_test[0])


def test_measurements_are_noisy_truth(cfg, samples_and_test):
    samples, _ = samples_and_test
    plant = TruePlant(cfg, cfg.robot_names)
    rel = []
    for i, name in enumerate(cfg.robot_names):
        df = samples[samples.robot == name]
        v, _ = plant.twist(df[["u_l", "u_r"]].to_numpy(), np.full(len(df), i))
        ok = np.abs(v) > 0.05
        rel.append((df["v_meas"].to_numpy()[ok] - v[ok]) / v[ok])
    rel = np.concatenate(rel)
    assert np.std(rel) == pytest.approx(0.03, rel=0.15)
    assert abs(np.mean(rel)) < 0.005


def test_pose_integrates_noiseless_truth(cfg, samples_and_test):
    samples, _ = samples_and_test
    plant = TruePlant(cfg, ["follower_2"])
    df = samples[samples.robot == "follower_2"].head(5)
    pose = np.zeros(3)
    for _, row in df.iterrows():
        v, om = plant.twist(np.array([[row.u_l, row.u_r]]))
        pose = integrate_arc(pose, v[0], om[0], cfg.data.hold_s)
        assert [row.x, row.y, row.theta] == pytest.approx(pose, abs=1e-9)


def test_test_set_noise_variance(cfg, samples_and_test):
    _, test = samples_and_test
    assert test["noise_var_v"].to_numpy() == pytest.approx(0.03**2 * test["v_true"].to_numpy() ** 2)
