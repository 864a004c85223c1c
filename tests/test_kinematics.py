"""Exact kinematics: arcs and lines against closed forms, mixing, frames."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.robot.kinematics import (
    integrate_arc,
    integrate_substeps,
    mix,
    to_robot_frame,
    twist_to_wheels,
    wheels_to_twist,
    wrap_angle,
)


def test_twist_of_wheels(cfg):
    r, axle = cfg.robot.wheel_radius_m, cfg.robot.axle_length_m
    v, om = wheels_to_twist(np.array(10.0), np.array(30.0), cfg.robot)
    assert v == pytest.approx(r * 20.0)
    assert om == pytest.approx(r * 20.0 / axle)
    wl, wr = twist_to_wheels(v, om, cfg.robot)
    assert (wl, wr) == (pytest.approx(10.0), pytest.approx(30.0))


def test_straight_line():
    end = integrate_arc(np.array([1.0, 2.0, np.pi / 6]), 0.3, 0.0, 2.0)
    assert end == pytest.approx([1.0 + 0.6 * np.cos(np.pi / 6), 2.0 + 0.6 * np.sin(np.pi / 6), np.pi / 6])


def test_arc_matches_circle():
    # v = 0.2 m/s, omega = 0.5 rad/s -> radius 0.4 m; start at the origin heading +x: centre (0, 0.4)
    v, om, t = 0.2, 0.5, 3.0
    end = integrate_arc(np.zeros(3), v, om, t)
    rad = v / om
    assert end[0] == pytest.approx(rad * np.sin(om * t), abs=1e-12)
    assert end[1] == pytest.approx(rad - rad * np.cos(om * t), abs=1e-12)
    assert end[2] == pytest.approx(om * t)


def test_full_turn_in_place_and_tiny_omega():
    assert integrate_arc(np.array([0.5, 0.5, 0.0]), 0.0, 2 * np.pi, 1.0) == pytest.approx([0.5, 0.5, 2 * np.pi])
    a = integrate_arc(np.zeros(3), 0.1, 1e-12, 1.0)
    assert a == pytest.approx([0.1, 5e-14, 1e-12], abs=1e-15)


def test_substeps_equal_repeated_arcs():
    rng = np.random.default_rng(0)
    v, om = rng.uniform(-0.3, 0.3, (2, 20)), rng.uniform(-5, 5, (2, 20))
    pose = np.array([[0.1, -0.2, 0.3], [1.0, 1.0, -2.0]])
    out = integrate_substeps(pose, v, om, 0.01)
    p = pose.copy()
    for k in range(20):
        p = integrate_arc(p, v[:, k], om[:, k], 0.01)
        assert out[:, k] == pytest.approx(p, abs=1e-12)


def test_mix_and_clip():
    u = mix(np.array([10.0, 45.0]), np.array([2.0, 10.0]), 50.0)
    assert u.tolist() == [[8.0, 12.0], [35.0, 50.0]]


def test_robot_frame_and_wrap():
    pose = np.array([1.0, 1.0, np.pi / 2])  # facing +y
    assert to_robot_frame(pose, np.array([1.0, 2.0])) == pytest.approx([1.0, 0.0])  # ahead
    assert to_robot_frame(pose, np.array([0.0, 1.0])) == pytest.approx([0.0, 1.0])  # to the left
    pts = to_robot_frame(np.stack([pose, pose]), np.array([[[1.0, 2.0], [2.0, 1.0]], [[1.0, 0.0], [1.0, 1.0]]]))
    assert pts.shape == (2, 2, 2) and pts[0, 1] == pytest.approx([0.0, -1.0])
    assert wrap_angle(np.array([3 * np.pi / 2, -3 * np.pi / 2, np.pi])) == pytest.approx(
        [-np.pi / 2, np.pi / 2, -np.pi]
    )
