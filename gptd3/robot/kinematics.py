"""Differential-drive kinematics shared by every backend and controller (paper eqs. 1 and 7).

Conventions: a pose is ``(x, y, theta)`` in metres and radians, world frame, theta from the x axis;
arrays of poses have shape ``(..., 3)``. Wheel speeds are in rad/s. The robot frame has x forward and
y to the left.
"""

from __future__ import annotations

import numpy as np

from gptd3.core.config import RobotConfig


def wheels_to_twist(w_l: np.ndarray, w_r: np.ndarray, robot: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds -> body twist: v = r (w_l + w_r) / 2, omega = r (w_r - w_l) / L.

    Args:
        w_l, w_r: Left and right wheel speeds (rad/s), any broadcastable shape.
        robot: Geometry (wheel radius r, axle length L).

    Returns:
        ``(v, omega)`` in m/s and rad/s, the broadcast shape of the inputs.
    """
    r, axle = robot.wheel_radius_m, robot.axle_length_m
    return r * (w_l + w_r) / 2.0, r * (w_r - w_l) / axle


def twist_to_wheels(v: np.ndarray, omega: np.ndarray, robot: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`wheels_to_twist`: body twist (m/s, rad/s) -> wheel speeds (rad/s)."""
    r, axle = robot.wheel_radius_m, robot.axle_length_m
    return (v - omega * axle / 2.0) / r, (v + omega * axle / 2.0) / r


def mix(u_x: np.ndarray, u_y: np.ndarray, limit: float) -> np.ndarray:
    """Controller outputs -> wheel commands: u_l = u_x - u_y, u_r = u_x + u_y, clipped to +-limit.

    ``u_x`` (forward channel) and ``u_y`` (turning channel) are in wheel units (rad/s), as in the paper's
    dual x/y paths. Returns an array of shape ``broadcast(u_x, u_y).shape + (2,)`` holding ``(u_l, u_r)``.
    """
    u_x, u_y = np.broadcast_arrays(np.asarray(u_x, dtype=float), np.asarray(u_y, dtype=float))
    return np.clip(np.stack([u_x - u_y, u_x + u_y], axis=-1), -limit, limit)


def wrap_angle(a: np.ndarray) -> np.ndarray:
    """Wrap angles to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def integrate_arc(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Exact pose after ``dt`` seconds at constant ``(v, omega)`` (a circular arc, or a straight line).

    Uses the chord form ``d = v dt sinc(omega dt / 2)`` along the mid heading ``theta + omega dt / 2``,
    which is exact for any omega and numerically stable as omega -> 0.

    Args:
        pose: ``(..., 3)`` start poses.
        v, omega: Linear and angular speed, broadcastable to ``pose[..., 0]``.
        dt: Duration (s).

    Returns:
        ``(..., 3)`` end poses; theta is not wrapped (callers wrap when they compare angles).
    """
    pose = np.asarray(pose, dtype=float)
    dth = np.asarray(omega, dtype=float) * dt
    chord = np.asarray(v, dtype=float) * dt * np.sinc(dth / (2.0 * np.pi))  # np.sinc(x) = sin(pi x)/(pi x)
    mid = pose[..., 2] + dth / 2.0
    return np.stack([pose[..., 0] + chord * np.cos(mid), pose[..., 1] + chord * np.sin(mid), pose[..., 2] + dth], -1)


def integrate_substeps(pose: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
    """Exact arcs over a sequence of physics steps, each with its own constant ``(v, omega)``.

    Args:
        pose: ``(..., 3)`` start poses.
        v, omega: ``(..., n)`` speeds of each of the n physics steps.
        dt: Physics step (s).

    Returns:
        ``(..., n, 3)`` poses at the end of each physics step.
    """
    pose = np.asarray(pose, dtype=float)
    v = np.asarray(v, dtype=float)
    dth = np.asarray(omega, dtype=float) * dt
    theta_end = pose[..., 2:3] + np.cumsum(dth, axis=-1)
    mid = theta_end - dth / 2.0
    chord = v * dt * np.sinc(dth / (2.0 * np.pi))
    x = pose[..., 0:1] + np.cumsum(chord * np.cos(mid), axis=-1)
    y = pose[..., 1:2] + np.cumsum(chord * np.sin(mid), axis=-1)
    return np.stack([x, y, theta_end], axis=-1)


def to_robot_frame(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """World points -> coordinates in the robot frame of ``pose`` (x forward, y left).

    Args:
        pose: ``(..., 3)``.
        points: ``(..., 2)`` or ``(..., M, 2)`` world points (broadcast against the pose's batch).

    Returns:
        Same shape as ``points``.
    """
    pose = np.asarray(pose, dtype=float)
    points = np.asarray(points, dtype=float)
    extra = points.ndim - pose.ndim
    p = pose.reshape(pose.shape[:-1] + (1,) * extra + (3,))
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    dx, dy = points[..., 0] - p[..., 0], points[..., 1] - p[..., 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)
