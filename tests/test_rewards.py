"""Every reward term against hand-computed values (paper eqs. 14-21, our readings in docs/method.md)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gptd3.core.config import RewardConfig
from gptd3.envs.rewards import (
    StepErrors,
    action_reward,
    dual_layer_reward,
    formation_reward,
    heading_reward,
    potential_change,
    progress_reward,
)


def test_terms():
    assert potential_change(0.5, 0.4, 5.0) == pytest.approx(0.5)  # error shrank: positive
    assert potential_change(0.4, 0.5, 5.0) == pytest.approx(-0.5)
    assert action_reward(12.0, 10.0, 0.2, -2.0) == 0.2
    assert action_reward(10.0, 10.0, 0.2, -2.0) == 0.2  # the boundary counts as meeting u_min
    assert action_reward(9.99, 10.0, 0.2, -2.0) == -2.0
    assert progress_reward(0.07, 0.034, 5.0) == pytest.approx(0.18)
    assert heading_reward(0.0) == 0.0
    assert heading_reward(np.pi) == pytest.approx(np.exp(-0.5) - 1.0)  # -0.393469
    assert heading_reward(-np.pi / 2) == pytest.approx(np.exp(-0.25) - 1.0)
    assert formation_reward(0.30, 0.29, 0.50, 0.48, 50.0, 1.0) == pytest.approx(0.52)


FAR = StepErrors(
    e_d_prev=0.5,
    e_d=0.45,
    e_x_prev=0.4,
    e_y_prev=0.3,
    e_x=0.36,
    e_y=0.27,
    dp_follower=0.07,
    dp_target=0.034,
    theta=1.0,
    u_norm=20.0,
)
NEAR = StepErrors(
    e_d_prev=0.2,
    e_d=0.1414,
    e_x_prev=0.12,
    e_y_prev=-0.16,
    e_x=0.1,
    e_y=-0.1,
    dp_follower=0.03,
    dp_target=0.034,
    theta=0.5,
    u_norm=25.0,
)


PAPER = RewardConfig(
    variant="literal",
    p_threshold_m=0.35,
    k_d=5.0,
    r1=0.2,
    u_min_rad_s=10.0,
    action_penalty=-2.0,
    k_p=5.0,
    k_dx=20.0,
    k_dy=20.0,
    k_e=2.0,
)
"""The paper's reward constants (5.3) and a dense weight of 2, written here so that the hand-computed values
below hold whatever params.yaml says."""


def test_dual_layer_far_regime():
    rc = PAPER
    r, t = dual_layer_reward(FAR, rc)
    assert t["r_dphi"] == pytest.approx(5.0 * 0.05)
    assert t["r_a"] == pytest.approx(0.2)
    assert t["r_dp"] == pytest.approx(5.0 * 0.036)
    assert t["r_theta"] == 0.0 and t["r_dphi_x"] == 0.0
    assert r == pytest.approx(0.25 + 0.2 + 0.18)


def test_dual_layer_near_regime():
    rc = PAPER
    r, t = dual_layer_reward(NEAR, rc)
    assert t["r_dphi_x"] == pytest.approx(20.0 * 0.02)
    assert t["r_dphi_y"] == pytest.approx(20.0 * 0.06)
    assert t["r_theta"] == pytest.approx(np.exp(-0.5 / (2 * np.pi)) - 1.0)
    assert t["r_a"] == 0.0 and t["r_dp"] == 0.0
    assert r == pytest.approx(0.4 + 1.2 + np.exp(-0.5 / (2 * np.pi)) - 1.0)


def test_regime_follows_the_error_before_the_action():
    rc = PAPER
    crossing = dataclasses.replace(FAR, e_d_prev=0.36, e_d=0.30)  # enters the threshold in this step
    _, t = dual_layer_reward(crossing, rc)
    assert t["r_dphi"] == pytest.approx(5.0 * 0.06) and t["r_dphi_x"] == 0.0


def test_dense_and_distance_variants():
    rc = PAPER.model_copy(update=dict(variant="dense"))
    r_lit, _ = dual_layer_reward(FAR, rc.model_copy(update=dict(variant="literal")))
    r, t = dual_layer_reward(FAR, rc)
    assert t["r_dense"] == pytest.approx(-2.0 * 0.45)
    assert r == pytest.approx(r_lit - 0.9)
    r, t = dual_layer_reward(NEAR, rc.model_copy(update=dict(variant="distance")))
    assert r == pytest.approx(-2.0 * 0.1414) and t["r_dphi_x"] == 0.0
