"""A MuJoCo physics plant for a team of Khepera I robots, driven by wheel-speed commands.

Each robot is a free-floating chassis (a primitive cylinder, frame origin on the floor midway between the two
tyre contact lines: Webots' body hanging below its axle, or the ballast disc on two casters, see
:mod:`gptd3.robot.mjcf`) with two hinge-jointed primitive-cylinder wheels. Each wheel has a velocity servo::

    torque = clip(kv * strength * u - kv * w, -limit, +limit)

plus joint damping (back-EMF) and Coulomb friction (MuJoCo ``frictionloss``) on the wheel joint, so the
no-load steady wheel speed is ``(kv * strength * u - friction) / (kv + damping)``: a gain near ``strength``
and a dead zone of ``friction / kv`` rad/s. The wheel speed a robot realises also depends on its mass,
payload, tyre radius and the floor, which is what this plant adds over the kinematic one.

The scene itself (the builds, the simulator settings and the MJCF) is :mod:`gptd3.robot.mjcf`; nothing here
reads the repository's configuration; callers build :class:`~gptd3.robot.mjcf.RobotBuild` and
:class:`~gptd3.robot.mjcf.SimSettings`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from gptd3.robot.mjcf import (
    _WHEEL_SIDES,
    UPRIGHT_MAX_TILT_RAD,
    RobotBuild,
    SimSettings,
    default_settings,
    mjcf,
    nominal_robot,
)


def _yaw(xmat: np.ndarray) -> np.ndarray:
    """Heading (rad, wrapped) of bodies with rotation matrices ``xmat`` ``(N, 9)``: the x-axis's direction."""
    return np.arctan2(xmat[:, 3], xmat[:, 0])


def _wrap(a: np.ndarray) -> np.ndarray:
    return (a + np.pi) % (2 * np.pi) - np.pi


class PhysicsTeam:
    """N robots in one MuJoCo scene, driven by wheel-speed commands; holds its state across calls.

    Args:
        robots: One build per robot.
        sim: The shared build and simulator settings.
        leader: Add the kinematic mocap body ``leader`` that :meth:`step` moves along ``leader_xy``.

    Attributes:
        n: Number of robots.
        sim: The settings.
        model, data: The MuJoCo model and data (for viewers and diagnostics; do not edit).
    """

    def __init__(self, robots: Sequence[RobotBuild], sim: SimSettings, leader: bool = False) -> None:
        if len(robots) == 0:
            raise ValueError("PhysicsTeam needs at least one robot")
        self.n = len(robots)
        self.sim = sim
        self.has_leader = bool(leader)
        self.model = mujoco.MjModel.from_xml_string(mjcf(robots, sim, leader))
        self.data = mujoco.MjData(self.model)
        m = self.model
        obj = mujoco.mjtObj
        self._body = np.array([mujoco.mj_name2id(m, obj.mjOBJ_BODY, f"r{i}") for i in range(self.n)])
        joints = [[mujoco.mj_name2id(m, obj.mjOBJ_JOINT, f"r{i}_j{s}") for s, _ in _WHEEL_SIDES] for i in range(self.n)]
        self._wheel_dof = m.jnt_dofadr[np.array(joints)]  # (N, 2)
        roots = [mujoco.mj_name2id(m, obj.mjOBJ_JOINT, f"r{i}_root") for i in range(self.n)]
        self._root_qpos = m.jnt_qposadr[np.array(roots)]  # (N,): x y z qw qx qy qz follow
        self._root_dof = m.jnt_dofadr[np.array(roots)]  # (N,): world linear velocity, then local angular
        # Which robot (N = the leader, -1 = the floor) each geom belongs to, for robot_contacts().
        owner = {int(b): i for i, b in enumerate(self._body)}
        for i in range(self.n):
            for s, _ in _WHEEL_SIDES:
                owner[mujoco.mj_name2id(m, obj.mjOBJ_BODY, f"r{i}_w{s}")] = i
        if self.has_leader:
            lb = mujoco.mj_name2id(m, obj.mjOBJ_BODY, "leader")
            owner[lb] = self.n
            self._leader_mocap = int(m.body_mocapid[lb])
        self._geom_owner = np.array([owner.get(int(b), -1) for b in m.geom_bodyid])
        self._ctrl_of = np.array(
            [[mujoco.mj_name2id(m, obj.mjOBJ_ACTUATOR, f"r{i}_m{s}") for s, _ in _WHEEL_SIDES] for i in range(self.n)]
        )
        self._theta = np.zeros(self.n)
        self._leader_heading = 0.0
        # A row along x, two body diameters apart, until the caller resets to its own poses.
        self.reset(np.c_[np.arange(self.n) * 4 * sim.body_radius_m, np.zeros(self.n), np.zeros(self.n)])

    def substeps(self, dt: float) -> int:
        """How many MuJoCo timesteps one step of ``dt`` seconds is; raises if ``dt`` is not a whole number."""
        k = round(dt / self.sim.timestep_s)
        if k < 1 or abs(k * self.sim.timestep_s - dt) > 1e-9 * max(dt, 1.0):
            raise ValueError(f"dt = {dt} s is not a whole number of {self.sim.timestep_s} s timesteps")
        return k

    def reset(self, poses: np.ndarray, leader_pose: np.ndarray | None = None) -> None:
        """Put robot i at ``poses[i] = (x, y, theta)`` at rest, wheels and casters just touching the floor.

        Args:
            poses: ``(N, 3)`` poses (m, m, rad); theta may be any real number (unwrapping continues from it).
            leader_pose: ``(3,)`` pose of the mocap leader, if the scene has one (default: the origin).
        """
        poses = np.asarray(poses, dtype=float)
        if poses.shape != (self.n, 3):
            raise ValueError(f"poses: expected shape ({self.n}, 3), got {poses.shape}")
        if leader_pose is not None and not self.has_leader:
            raise ValueError("leader_pose given but the scene has no leader (leader=False)")
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)  # zero velocities, controls and solver warm start: a reproducible start
        for i, (x, y, th) in enumerate(poses):
            a = self._root_qpos[i]
            d.qpos[a : a + 7] = (x, y, 0.0, math.cos(th / 2), 0.0, 0.0, math.sin(th / 2))
        self._theta = poses[:, 2].copy()
        if self.has_leader:
            lp = np.zeros(3) if leader_pose is None else np.asarray(leader_pose, dtype=float)
            self._set_leader(lp[:2], float(lp[2]))
        mujoco.mj_forward(m, d)

    def _set_leader(self, xy: np.ndarray, heading: float) -> None:
        self._leader_heading = heading
        self.data.mocap_pos[self._leader_mocap] = (xy[0], xy[1], 0.0)
        self.data.mocap_quat[self._leader_mocap] = (math.cos(heading / 2), 0.0, 0.0, math.sin(heading / 2))

    def _move_leader(self, xy: np.ndarray, k: int) -> None:
        """Move the leader from where it is to ``xy`` over ``k`` timesteps (linear), stepping the physics."""
        start = self.data.mocap_pos[self._leader_mocap, :2].copy()
        delta = np.asarray(xy, dtype=float) - start
        # Heading follows the motion; a leader standing still keeps its heading.
        heading = math.atan2(delta[1], delta[0]) if np.hypot(*delta) > 1e-9 else self._leader_heading
        for j in range(1, k + 1):
            # Interpolating avoids teleporting the leader into a follower by a whole step's displacement.
            self._set_leader(start + delta * (j / k), heading)
            mujoco.mj_step(self.model, self.data)

    def step(
        self,
        wheel_cmd: np.ndarray,
        n_steps: int,
        dt: float,
        rng: np.random.Generator | None = None,
        noise_frac: float = 0.0,
        leader_xy: np.ndarray | None = None,
    ) -> np.ndarray:
        """Hold wheel commands for ``n_steps`` steps of ``dt`` seconds.

        Args:
            wheel_cmd: ``(N, 2)`` commanded wheel speeds (left, right), rad/s; clipped to the wheel limit.
            n_steps: Number of dt steps.
            dt: Step length (s); a whole number of MuJoCo timesteps.
            rng: Noise source; with ``noise_frac > 0`` each wheel's set-point is multiplied by
                ``1 + noise_frac * N(0, 1)``, drawn afresh every dt step (actuator noise), after the clipping.
            noise_frac: Relative set-point noise.
            leader_xy: ``(n_steps, 2)`` where the mocap leader is at the end of each dt step (m); it moves
                linearly there during the step and heads along its motion. Needs ``leader=True``.

        Returns:
            ``(N, n_steps, 3)`` true poses ``(x, y, theta)`` after each dt step (the frame origin: on the floor
            midway between the wheels, where Webots' Khepera has its origin too), theta unwrapped continuously
            across calls.
        """
        u = np.clip(np.asarray(wheel_cmd, dtype=float), -self.sim.wheel_limit_rad_s, self.sim.wheel_limit_rad_s)
        if u.shape != (self.n, 2):
            raise ValueError(f"wheel_cmd: expected shape ({self.n}, 2), got {u.shape}")
        if leader_xy is not None:
            if not self.has_leader:
                raise ValueError("leader_xy given but the scene has no leader (leader=False)")
            leader_xy = np.asarray(leader_xy, dtype=float).reshape(n_steps, 2)
        k = self.substeps(dt)
        noisy = rng is not None and noise_frac > 0
        out = np.empty((self.n, n_steps, 3))
        for s in range(n_steps):
            cmd = u * (1.0 + noise_frac * rng.standard_normal(u.shape)) if noisy else u
            self.data.ctrl[self._ctrl_of] = cmd
            if leader_xy is None:
                mujoco.mj_step(self.model, self.data, nstep=k)
            else:
                self._move_leader(leader_xy[s], k)
            self._theta = self._theta + _wrap(self._yaw_now() - self._theta)
            out[:, s, :2] = self.data.xpos[self._body, :2]
            out[:, s, 2] = self._theta
        return out

    def _yaw_now(self) -> np.ndarray:
        return _yaw(self.data.xmat[self._body])

    def poses(self) -> np.ndarray:
        """``(N, 3)`` poses ``(x, y, theta)`` now (m, m, rad; theta continuous with :meth:`step`'s)."""
        th = self._theta + _wrap(self._yaw_now() - self._theta)
        return np.c_[self.data.xpos[self._body, :2], th]

    def leader_pose(self) -> np.ndarray:
        """``(3,)`` pose of the mocap leader now (x, y, heading)."""
        if not self.has_leader:
            raise ValueError("the scene has no leader")
        return np.r_[self.data.mocap_pos[self._leader_mocap, :2], self._leader_heading]

    def body_velocity(self) -> np.ndarray:
        """``(N, 3)`` velocity of each robot's frame origin in its own frame: forward, sideways (m/s), yaw rate."""
        d = self.data
        lin = d.qvel[self._root_dof[:, None] + np.arange(3)]  # (N, 3) world frame
        ang_local = d.qvel[self._root_dof[:, None] + np.arange(3, 6)]  # (N, 3) body frame
        rot = d.xmat[self._body].reshape(self.n, 3, 3)
        v_body = np.einsum("nji,nj->ni", rot, lin)  # R^T v
        yaw_rate = np.einsum("nj,nj->n", rot[:, 2, :], ang_local)  # z-component of R w
        return np.c_[v_body[:, 0], v_body[:, 1], yaw_rate]

    def twist(self) -> np.ndarray:
        """``(N, 2)``: body-frame forward speed v (m/s) and yaw rate omega (rad/s) now."""
        return self.body_velocity()[:, [0, 2]]

    def wheel_speeds(self) -> np.ndarray:
        """``(N, 2)`` wheel joint speeds (left, right), rad/s; positive drives forward."""
        return self.data.qvel[self._wheel_dof].copy()

    def robot_contacts(self) -> int:
        """Number of contacts now between geoms of two different robots, or of a robot and the leader."""
        ncon = self.data.ncon
        if ncon == 0:
            return 0
        owners = self._geom_owner[self.data.contact.geom[:ncon]]  # (ncon, 2)
        return int(np.sum((owners[:, 0] >= 0) & (owners[:, 1] >= 0) & (owners[:, 0] != owners[:, 1])))

    def upright(self) -> np.ndarray:
        """``(N,)`` bool: each chassis's z-axis is within 30 degrees of vertical."""
        return self.data.xmat[self._body, 8] > math.cos(UPRIGHT_MAX_TILT_RAD)


def hold_measurement(poses: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """The "measured (v, omega)" sample of a held command.

    The first half of the hold is the motor's transient, so only the second half counts: from the pose after
    step ``T // 2`` (index ``T // 2 - 1``) to the last pose, ``T - T // 2`` steps later. The mean forward
    speed is the displacement projected on the mean heading, divided by the duration and by
    ``sinc(dtheta / 2)``: the chord of a constant-speed arc is shorter than the arc by exactly that factor
    (2 % for one wheel at 50 rad/s and the other stopped, over 0.1 s), so a constant-velocity arc is measured
    exactly.
    The mean yaw rate is the heading change divided by the duration.

    Args:
        poses: ``(N, T, 3)`` poses after each dt step of the hold, theta continuous; ``T >= 2``.
        dt: Step length (s).

    Returns:
        ``(v, omega)``: ``(N,)`` mean forward speed (m/s) and ``(N,)`` mean yaw rate (rad/s).
    """
    poses = np.asarray(poses, dtype=float)
    t = poses.shape[1]
    if poses.ndim != 3 or t < 2:
        raise ValueError(f"poses: expected shape (N, T >= 2, 3), got {poses.shape}")
    a, b = poses[:, t // 2 - 1], poses[:, -1]
    duration = (t - t // 2) * dt
    dth = b[:, 2] - a[:, 2]
    mean_heading = a[:, 2] + dth / 2
    chord = (b[:, 0] - a[:, 0]) * np.cos(mean_heading) + (b[:, 1] - a[:, 1]) * np.sin(mean_heading)
    v = chord / np.sinc(dth / (2 * np.pi)) / duration  # np.sinc(x) = sin(pi x) / (pi x)
    return v, dth / duration


def step_cost_us(n_robots: int = 5, control_steps: int = 200, seed: int = 0) -> float:
    """Microseconds per control step (20 steps of 0.01 s) of an n-robot scene under random commands.

    Runs on one thread (MuJoCo's stepping is single-threaded). Robots start 1 m apart so that the cost is
    the free-driving cost, without robot-robot contacts. New commands every control step.

    Args:
        n_robots: Robots in the scene.
        control_steps: Control steps timed (after one untimed warm-up step).
        seed: Seed of the random commands.
    """
    sim = default_settings()
    team = PhysicsTeam([nominal_robot()] * n_robots, sim)
    team.reset(np.c_[np.arange(n_robots), np.zeros(n_robots), np.zeros(n_robots)])
    rng = np.random.default_rng(seed)
    cmds = rng.uniform(-sim.wheel_limit_rad_s, sim.wheel_limit_rad_s, (control_steps + 1, n_robots, 2))
    team.step(cmds[0], 20, 0.01)
    t0 = time.perf_counter()
    for c in cmds[1:]:
        team.step(c, 20, 0.01)
    return (time.perf_counter() - t0) / control_steps * 1e6


UNLOADED_FRAC = 0.1
"""A tyre counts as unloaded while it carries less than this share of its static load (at rest)."""


class _TyreGauge:
    """The normal load on each tyre of robot 0 of ``team`` and its chassis's pitch, one timestep at a time."""

    def __init__(self, team: PhysicsTeam) -> None:
        self.team, self.model, self.data = team, team.model, team.data
        self.body = int(team._body[0])
        name = lambda s: mujoco.mj_name2id(team.model, mujoco.mjtObj.mjOBJ_GEOM, f"r0_t{s}")  # noqa: E731
        self.tyres = [name(s) for s, _ in _WHEEL_SIDES]
        self._force = np.zeros(6)
        team.step(np.zeros((1, 2)), round(0.2 / team.sim.timestep_s), team.sim.timestep_s)  # come to rest
        self.static = self.loads()

    def loads(self) -> np.ndarray:
        """``(2,)`` normal force on the (left, right) tyre now (N)."""
        d, out = self.data, np.zeros(2)
        for c in range(d.ncon):
            pair = (int(d.contact.geom1[c]), int(d.contact.geom2[c]))
            for k, g in enumerate(self.tyres):
                if g in pair:
                    mujoco.mj_contactForce(self.model, d, c, self._force)
                    out[k] += self._force[0]
        return out

    def pitch_deg(self) -> float:
        """The chassis's pitch now: the angle of its x-axis out of the floor plane (degrees, unsigned)."""
        return math.degrees(math.asin(min(1.0, abs(float(self.data.xmat[self.body, 6])))))

    def drive(self, u: np.ndarray, n: int) -> tuple[np.ndarray, np.ndarray]:
        """Hold ``u`` ``(2,)`` for ``n`` timesteps; ``(n, 2)`` tyre loads over their static loads and ``(n,)``
        pitches (degrees), after each timestep."""
        load, pitch, ts = np.empty((n, 2)), np.empty(n), self.team.sim.timestep_s
        for k in range(n):
            self.team.step(np.asarray(u, dtype=float).reshape(1, 2), 1, ts)
            load[k], pitch[k] = self.loads() / self.static, self.pitch_deg()
        return load, pitch


@dataclass(frozen=True)
class StepResponse:
    """How fast one robot's body follows a step of both wheel commands (see :func:`step_response`).

    Attributes:
        rise_s: Time from a 0 -> ``u`` step at rest until the forward speed is 90 % of its new steady value.
        reversal_s: Time from a ``+u -> -u`` step until the speed has covered 90 % of the change.
        peak_accel_m_s2: Largest acceleration of the robot's centre of mass over any 10 ms window of either
            step (what the tyre-floor friction must supply: at most ``mu g``).
        min_tyre_load_frac: Smallest share of the weight the two tyres together carry during either step.
        min_tyre_load_static: Smallest load of either tyre during either step, over its static load.
        unloaded_s: How long either tyre carries less than :data:`UNLOADED_FRAC` of its static load (s).
        peak_pitch_deg: Largest pitch of the chassis during either step (degrees).
        steady_m_s: The steady forward speed at ``+u`` (m/s).
    """

    rise_s: float
    reversal_s: float
    peak_accel_m_s2: float
    min_tyre_load_frac: float
    min_tyre_load_static: float
    unloaded_s: float
    peak_pitch_deg: float
    steady_m_s: float


def _t90(v: np.ndarray, v0: float, v1: float, ts: float) -> float:
    """First time (s, at timestep ``ts`` resolution) that ``v`` has covered 90 % of the way from v0 to v1."""
    reached = (v - v0) / (v1 - v0) >= 0.9
    return float((int(np.argmax(reached)) + 1) * ts) if reached.any() else math.inf


def step_response(build: RobotBuild, sim: SimSettings, u: float = 40.0, settle_s: float = 1.0) -> StepResponse:
    """Measure one robot's response to a step of both wheels, 0 -> ``u`` and then ``+u -> -u`` (rad/s).

    The robot first comes to rest on its tyres (0.2 s at a zero command: the tyres' static loads), then each
    step is held ``settle_s`` seconds, stepped one MuJoCo timestep at a time; the speed at the end of a step is
    its steady value.
    """
    team = PhysicsTeam([build], sim)
    gauge = _TyreGauge(team)
    model, data, ts, body = team.model, team.data, sim.timestep_s, gauge.body
    weight = float(model.body_subtreemass[body] * -model.opt.gravity[2])
    n = round(settle_s / ts)
    v, com, load, pitch = np.empty(2 * n), np.empty(2 * n), np.empty((2 * n, 2)), np.empty(2 * n)
    for k in range(2 * n):
        team.step(np.array([[u, u]] if k < n else [[-u, -u]]), 1, ts)
        v[k] = team.twist()[0, 0]
        mujoco.mj_subtreeVel(model, data)
        com[k] = data.subtree_linvel[body, 0]  # the robot heads along +x
        load[k], pitch[k] = gauge.loads(), gauge.pitch_deg()
    window = max(1, round(0.01 / ts))
    share = load / gauge.static
    return StepResponse(
        rise_s=_t90(v[:n], 0.0, v[n - 1], ts),
        reversal_s=_t90(v[n:], v[n - 1], v[-1], ts),
        peak_accel_m_s2=float(np.abs(com[window:] - com[:-window]).max() / (window * ts)),
        min_tyre_load_frac=float(load.sum(axis=1).min() / weight),
        min_tyre_load_static=float(share.min()),
        unloaded_s=float(np.sum(share.min(axis=1) < UNLOADED_FRAC) * ts),
        peak_pitch_deg=float(pitch.max()),
        steady_m_s=float(v[n - 1]),
    )


def command_loads(build: RobotBuild, sim: SimSettings, commands: np.ndarray, hold_s: float) -> dict[str, float]:
    """The tyres' loads while one robot drives ``commands`` ``(n, 2)`` (rad/s) one after the other from rest,
    each held ``hold_s`` seconds (the data protocol), stepped one MuJoCo timestep at a time.

    Returns:
        ``unloaded_share``: share of the timesteps in which either tyre carries less than
        :data:`UNLOADED_FRAC` of its static load; ``min_tyre_load_static``: the smallest load of either tyre
        over its static load; ``peak_pitch_deg``: the chassis's largest pitch (degrees).
    """
    gauge = _TyreGauge(PhysicsTeam([build], sim))
    n = max(1, round(hold_s / sim.timestep_s))
    runs = [gauge.drive(c, n) for c in np.asarray(commands, dtype=float)]
    load = np.concatenate([r[0] for r in runs])
    pitch = np.concatenate([r[1] for r in runs])
    return {
        "unloaded_share": float(np.mean(load.min(axis=1) < UNLOADED_FRAC)),
        "min_tyre_load_static": float(load.min()),
        "peak_pitch_deg": float(pitch.max()),
    }
