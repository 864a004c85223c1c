"""Leader paths, formation-slot targets and the physical lower bound on settling.

A :class:`Trajectory` holds a reference sampled at every physics step ``k = 0..K`` (K = episode steps):
position, heading, speed and turn rate. Positions are analytic; velocities are central differences on
the physics grid (second order), so any path and any slot offset is handled the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gptd3.core.config import PathConfig, RandomisationConfig, ScenarioConfig

STARTS = ("origin", "untrained")
"""The paper's two stage-1 test starts: names of ``scenario.starts`` (the config requires both)."""


def path_positions(path: PathConfig, t: np.ndarray) -> np.ndarray:
    """Leader position ``(T, 2)`` at times ``t`` (s) on ``path``."""
    t = np.asarray(t, dtype=float)
    cx, cy = path.center_m
    if path.kind == "circle":
        turn = -1.0 if path.clockwise else 1.0
        phi = -np.pi / 2 + turn * 2 * np.pi * t / path.period_s  # start at the bottom
        return np.stack([cx + path.radius_m * np.cos(phi), cy + path.radius_m * np.sin(phi)], -1)
    if path.kind == "line":
        d = path.speed_m_s * t
        return np.stack([cx + d * np.cos(path.heading_rad), cy + d * np.sin(path.heading_rad)], -1)
    if path.kind == "sine":
        d = path.speed_m_s * t
        side = path.radius_m * np.sin(2 * np.pi * t / path.period_s)
        c, s = np.cos(path.heading_rad), np.sin(path.heading_rad)
        return np.stack([cx + d * c - side * s, cy + d * s + side * c], -1)
    if path.kind == "figure_eight":
        phi = 2 * np.pi * t / path.period_s
        return np.stack([cx + path.radius_m * np.sin(phi), cy + 0.5 * path.radius_m * np.sin(2 * phi)], -1)
    raise ValueError(f"unknown path kind {path.kind!r}")  # the config loader rejects this earlier


@dataclass(frozen=True)
class Trajectory:
    """A reference sampled on the physics grid.

    Attributes:
        t: ``(K+1,)`` times (s).
        pos: ``(K+1, 2)`` positions (m).
        heading: ``(K+1,)`` direction of motion (rad, unwrapped).
        speed: ``(K+1,)`` speed (m/s).
        omega: ``(K+1,)`` turn rate (rad/s).
        leader_heading: ``(K+1,)`` the leader's heading (equals ``heading`` for the leader itself).
    """

    t: np.ndarray
    pos: np.ndarray
    heading: np.ndarray
    speed: np.ndarray
    omega: np.ndarray
    leader_heading: np.ndarray

    @property
    def steps(self) -> int:
        """K, the number of physics steps."""
        return len(self.t) - 1

    @property
    def pose(self) -> np.ndarray:
        """``(K+1, 3)`` positions with the direction of motion."""
        return np.column_stack([self.pos, self.heading])


def _differentiate(pos: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    vel = np.gradient(pos, dt, axis=0, edge_order=2)
    heading = np.unwrap(np.arctan2(vel[:, 1], vel[:, 0]))
    speed = np.hypot(vel[:, 0], vel[:, 1])
    omega = np.gradient(heading, dt, edge_order=2)
    return heading, speed, omega


def leader_trajectory(sc: ScenarioConfig, path_name: str | None = None, steps: int | None = None) -> Trajectory:
    """The leader's reference on ``scenario.paths[path_name]`` (default ``scenario.path``)."""
    return path_trajectory(sc, sc.paths[path_name or sc.path], steps)


def sample_path(rz: RandomisationConfig, rng: np.random.Generator) -> PathConfig:
    """A training path of the ``randomised`` TD3_1 variant: a line with probability ``line_fraction``,
    else a circle, clockwise with probability ``clockwise_fraction``, with centre, radius and speed, or
    start, heading and speed, uniform in the ranges of ``rz`` (never a figure-eight)."""
    if rng.uniform() < rz.line_fraction:
        return random_line(rz, rng)
    return random_circle(rz, rng)


def random_line(rz: RandomisationConfig, rng: np.random.Generator) -> PathConfig:
    """A line with start, heading and speed uniform in the ranges of ``rz`` (drawn in that order)."""
    start = (rng.uniform(*rz.line_start_m[0]), rng.uniform(*rz.line_start_m[1]))
    heading, speed = rng.uniform(-np.pi, np.pi), rng.uniform(*rz.line_speed_m_s)
    return PathConfig(kind="line", center_m=start, radius_m=0.0, period_s=30.0, heading_rad=heading, speed_m_s=speed)


def random_circle(rz: RandomisationConfig, rng: np.random.Generator, clockwise: bool | None = None) -> PathConfig:
    """A circle with radius, centre and speed uniform in the ranges of ``rz`` (drawn in that order), then, unless
    ``clockwise`` says, clockwise with probability ``rz.clockwise_fraction``."""
    radius = rng.uniform(*rz.circle_radius_m)
    center = (rng.uniform(*rz.circle_center_m[0]), rng.uniform(*rz.circle_center_m[1]))
    period = 2.0 * np.pi * radius / rng.uniform(*rz.circle_speed_m_s)
    if clockwise is None:
        clockwise = bool(rz.clockwise_fraction > 0 and rng.uniform() < rz.clockwise_fraction)
    return PathConfig(
        kind="circle",
        center_m=center,
        radius_m=radius,
        period_s=period,
        heading_rad=0.0,
        speed_m_s=0.0,
        clockwise=clockwise,
    )


def path_trajectory(sc: ScenarioConfig, path: PathConfig, steps: int | None = None) -> Trajectory:
    """The leader's reference on ``path``, sampled on the physics grid of ``sc``."""
    k = np.arange((steps or sc.episode_steps) + 1)
    t = k * sc.dt_s
    pos = path_positions(path, t)
    heading, speed, omega = _differentiate(pos, sc.dt_s)
    return Trajectory(t, pos, heading, speed, omega, heading)


def slot_trajectory(leader: Trajectory, slot: tuple[float, float], dt: float) -> Trajectory:
    """Where a follower should be: ``p_leader + R(theta_leader) @ slot`` (slot in the leader frame)."""
    sx, sy = slot
    c, s = np.cos(leader.leader_heading), np.sin(leader.leader_heading)
    pos = leader.pos + np.stack([c * sx - s * sy, s * sx + c * sy], -1)
    if sx == 0.0 and sy == 0.0:
        return leader
    heading, speed, omega = _differentiate(pos, dt)
    return Trajectory(leader.t, pos, heading, speed, omega, leader.leader_heading)


def settling_bound_steps(target: Trajectory, start: tuple[float, float, float] | np.ndarray, v_max: float) -> int:
    """Physical lower bound on the settling step from a start pose.

    The first physics step k at which the target is within reach of a robot driving straight at top
    speed from the start: ``min k with |p_target(k) - p0| <= v_max * k * dt``. No controller can settle
    earlier (it ignores turning time, so the bound is optimistic). Returns K + 1 if never reachable.
    """
    p0 = np.asarray(start, dtype=float)[:2]
    dist = np.linalg.norm(target.pos - p0, axis=1)
    ok = np.nonzero(dist <= v_max * target.t)[0]
    return int(ok[0]) if len(ok) else target.steps + 1


def stage1_target(scenario: ScenarioConfig, path_name: str | None = None) -> Trajectory:
    """Stage 1 tracks the leader itself (zero slot offset)."""
    return leader_trajectory(scenario, path_name)
