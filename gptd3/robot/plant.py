"""The "true" robot plant: Khepera I robots with hidden physical differences, on two backends.

This module, and the data-synthesis stage through it, are the only code that reads the hidden robot
builds (``plant.robots`` in params.yaml). Everything a controller or a learner sees goes through the
plants' methods, which return poses, velocities and noisy measurements, never the parameters.

* :class:`PhysicsPlant` (backend ``mujoco``, the default): the robots in one MuJoCo scene
  (:mod:`gptd3.robot.physics`): mass, inertia, motors that take time to reach a set-point and saturate, tyres
  that grip through friction, bodies that collide. It holds its state across control steps.
* :class:`TruePlant` (backend ``kinematic``): the same robots' steady state, without inertia, slip or
  contact. Per wheel, the velocity servo ``torque = kv * s * u - kv * w`` against back-EMF damping ``b``
  and Coulomb friction ``f`` settles at ``w = (kv * s * |u| - f) / (kv + b)``; seen through a tyre of
  radius ``r * c``, the wheel speed that moves the robot is::

      w = k * sign(u) * max(|u| - d, 0),   k = s * c * kv / (kv + b),   d = f / (kv * s),

  clipped to the wheel limit. Payload and floor friction only matter in the physics.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence

import numpy as np

from gptd3.core.config import ROBOT_NAMES_HINT, ConfigError, PlantChange, PlantConfig, RobotConfig
from gptd3.robot import mjcf, physics
from gptd3.robot.kinematics import integrate_substeps, wheels_to_twist

NO_CHANGE = PlantChange()

TORQUE_LIMITED = {"servo": 0.1, "torque_limit": 0.2, "friction": 0.1}
"""The ``torque_limited`` motors, as factors on the default (``webots``) ones: servo gain kv and back-EMF
damping / 10, torque limits / 5, wheel-joint Coulomb friction / 10. They give back the motors of earlier
runs (kv 1e-4 N m s, limits 0.8-1.1e-3 N m), whose torque, not the tyres' grip, limits the acceleration: a
0.2 s hold then measures the robot still accelerating. The steady-state map (gain kv / (kv + damping),
dead zone friction / kv) is the same on both motors."""


def robot_names(plant: PlantConfig) -> tuple[str, ...]:
    """Every robot of the plant, in params.yaml order (leader first): their names are public, their builds
    are not."""
    return tuple(plant.robots)


def check_name(plant: PlantConfig, name: str, key: str = "robot name") -> str:
    """``name`` if it is one of the plant's robots, else a ConfigError naming ``key`` and the choices."""
    if name not in plant.robots:
        choices = ", ".join(plant.robots)
        raise ConfigError(f"{key}: expected {ROBOT_NAMES_HINT} ({choices}), got {json.dumps(name)}")
    return name


def motor_factors(plant: PlantConfig, change: PlantChange = NO_CHANGE) -> dict[str, float]:
    """Factors on servo gain and damping, torque limits and friction for the run's motors with ``change``."""
    slow = plant.motors == "torque_limited" or change.motors == "torque_limited"
    return TORQUE_LIMITED if slow else {"servo": 1.0, "torque_limit": 1.0, "friction": 1.0}


def actuator_map(u: np.ndarray, gain: np.ndarray, dead_zone: np.ndarray, limit: float) -> np.ndarray:
    """Commanded -> effective wheel speed (rad/s) of the kinematic plant, elementwise with broadcasting.

    Args:
        u: Commanded wheel speeds (rad/s), e.g. shape ``(R, 2)`` for ``(u_l, u_r)`` of R robots.
        gain, dead_zone: Per-wheel gain k and dead zone d (rad/s), broadcastable to ``u``.
        limit: Wheel speed limit (rad/s); commands are clipped to it first, outputs too.
    """
    u = np.clip(np.asarray(u, dtype=float), -limit, limit)
    w = gain * np.sign(u) * np.maximum(np.abs(u) - dead_zone, 0.0)
    return np.clip(w, -limit, limit)


def sim_settings(robot: RobotConfig, plant: PlantConfig, change: PlantChange = NO_CHANGE) -> mjcf.SimSettings:
    """The simulator settings of ``plant.physics`` and the public geometry, with the floor and motors of
    ``change``."""
    ph, rb = plant.physics, robot
    servo = motor_factors(plant, change)["servo"]
    return mjcf.SimSettings(
        timestep_s=ph.timestep_s,
        wheel_radius_m=rb.wheel_radius_m,
        axle_length_m=rb.axle_length_m,
        wheel_limit_rad_s=rb.wheel_limit_rad_s,
        body_radius_m=rb.body_radius_m,
        body_height_m=ph.body_height_m,
        body_mass_kg=ph.body_mass_kg,
        wheel_mass_kg=ph.wheel_mass_kg,
        wheel_width_m=ph.wheel_width_m,
        motor_kv_nm_s=ph.motor_kv_nm_s * servo,
        back_emf_nm_s=ph.back_emf_nm_s * servo,
        armature_kg_m2=ph.armature_kg_m2,
        tyre_friction=tuple(ph.tyre_friction),
        floor_friction_scale=change.floor_friction,
        chassis=plant.chassis,
    )


def builds(
    plant: PlantConfig, names: Sequence[str], change: PlantChange = NO_CHANGE, mismatch: Mapping[str, str] | None = None
) -> list[mjcf.RobotBuild]:
    """The physical build of each robot in ``names``, with ``change`` applied (``change.mismatch``: each robot
    really has the build of its partner in ``mismatch``, ``evaluate.robustness.mismatch``)."""
    if change.mismatch and mismatch is None:
        raise ValueError("a change with mismatch needs the mismatch pairs (evaluate.robustness.mismatch)")
    sources = [mismatch.get(n, n) if change.mismatch else n for n in names]
    ph = plant.physics
    nominal_mass = ph.body_mass_kg + 2 * ph.wheel_mass_kg + 2 * mjcf.CASTER_MASS_KG
    motors = motor_factors(plant, change)
    out = []
    for src in sources:
        b = plant.robots[check_name(plant, src)]
        out.append(
            mjcf.RobotBuild(
                motor_strength=tuple(s * m for s, m in zip(b.motor_strength, change.motor_strength, strict=True)),
                torque_limit_nm=tuple(t * motors["torque_limit"] for t in b.torque_limit_nm),
                wheel_friction_nm=tuple(f * motors["friction"] for f in b.wheel_friction_nm),
                tyre_radius_scale=tuple(c * m for c, m in zip(b.tyre_radius_scale, change.tyre_radius, strict=True)),
                payload_kg=b.payload_kg + change.payload_frac * nominal_mass,
            )
        )
    return out


def _noise_frac(plant: PlantConfig, change: PlantChange) -> float:
    return plant.speed_noise_frac if change.speed_noise_frac is None else change.speed_noise_frac


class _Sensors:
    """What both plants share: relative speed noise on measurements and pose noise on observations."""

    speed_noise_frac: float
    pose_noise: np.ndarray

    def _init_sensors(self, plant: PlantConfig, change: PlantChange) -> None:
        self.speed_noise_frac = _noise_frac(plant, change)
        p = plant
        self.pose_noise = np.array([p.pose_noise_xy_m, p.pose_noise_xy_m, p.pose_noise_theta_rad], dtype=float)

    def add_speed_noise(self, v: np.ndarray, omega: np.ndarray, rng: np.random.Generator):
        """Gaussian noise with std ``speed_noise_frac * |value|`` on each of v and omega."""
        s = self.speed_noise_frac
        return v * (1.0 + s * rng.standard_normal(np.shape(v))), omega * (
            1.0 + s * rng.standard_normal(np.shape(omega))
        )

    def observe(self, pose: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
        """What a controller measures of a true pose: Gaussian noise of a few mm / a fraction of a degree."""
        if rng is None:
            return np.array(pose, dtype=float)
        return pose + self.pose_noise * rng.standard_normal(np.shape(pose))


class TruePlant(_Sensors):
    """The kinematic backend: a batch of true robots' steady-state wheel maps, indexed like ``names``.

    Args:
        robot: The public robot geometry.
        plant: The plant section (the hidden builds, motors and sensor noise).
        names: Which robots (keys of ``plant.robots``), in the batch order.
        change: A change of the robots (robustness); payload and floor friction have no steady-state effect.
        mismatch: Robot -> the robot whose build it really has, for a ``change`` with ``mismatch``.
    """

    def __init__(
        self,
        robot: RobotConfig,
        plant: PlantConfig,
        names: Sequence[str],
        change: PlantChange = NO_CHANGE,
        mismatch: Mapping[str, str] | None = None,
    ) -> None:
        self.robot = robot
        self.names = tuple(check_name(plant, n) for n in names)
        sim = sim_settings(robot, plant, change)
        bs = builds(plant, self.names, change, mismatch)
        strength = np.array([b.motor_strength for b in bs], dtype=float)  # (R, 2)
        tyre = np.array([b.tyre_radius_scale for b in bs], dtype=float)
        friction = np.array([b.wheel_friction_nm for b in bs], dtype=float)
        self._gain = strength * tyre * sim.motor_kv_nm_s / (sim.motor_kv_nm_s + sim.back_emf_nm_s)
        self._dead_zone = friction / (sim.motor_kv_nm_s * strength)
        self._init_sensors(plant, change)

    def __len__(self) -> int:
        return len(self.names)

    def wheel_speeds(self, u: np.ndarray, idx: np.ndarray | slice = slice(None)) -> np.ndarray:
        """Effective wheel speeds ``(B, 2)`` for commands ``u`` ``(B, 2)`` of robots ``idx``."""
        return actuator_map(u, self._gain[idx], self._dead_zone[idx], self.robot.wheel_limit_rad_s)

    def twist(self, u: np.ndarray, idx: np.ndarray | slice = slice(None)) -> tuple[np.ndarray, np.ndarray]:
        """Noise-free true ``(v, omega)`` for wheel commands ``u`` of shape ``(B, 2)``."""
        w = self.wheel_speeds(u, idx)
        return wheels_to_twist(w[..., 0], w[..., 1], self.robot)

    def step(self, pose, u, n_sub: int, dt: float, rng, idx=slice(None)) -> np.ndarray:
        """Hold wheel commands ``u`` ``(B, 2)`` for ``n_sub`` steps of ``dt`` from poses ``(B, 3)``.

        With ``rng``, the realised v, omega get fresh relative noise at every step (slip); None = noiseless.
        Returns ``(B, n_sub, 3)`` true poses after each step (exact arcs).
        """
        v, om = self.twist(u, idx)
        v = np.repeat(v[..., None], n_sub, axis=-1)
        om = np.repeat(om[..., None], n_sub, axis=-1)
        if rng is not None and self.speed_noise_frac > 0:
            v, om = self.add_speed_noise(v, om, rng)
        return integrate_substeps(pose, v, om, dt)


class PhysicsPlant(_Sensors):
    """The mujoco backend: robots ``names`` in one MuJoCo scene, stepped together; holds its state.

    Args:
        robot: The public robot geometry.
        plant: The plant section (the hidden builds, the simulator settings, motors and sensor noise).
        names: Which robots, in scene order.
        change: A change of the robots or the floor (robustness).
        leader: Add the leader as a kinematic body that :meth:`step` moves (formations: robots can touch it).
        mismatch: Robot -> the robot whose build it really has, for a ``change`` with ``mismatch``.

    With an ``rng``, each wheel's set-point gets relative noise ``speed_noise_frac`` at every step of
    ``dt`` (actuator noise, the physical counterpart of the kinematic plant's slip noise).
    """

    def __init__(
        self,
        robot: RobotConfig,
        plant: PlantConfig,
        names: Sequence[str],
        change: PlantChange = NO_CHANGE,
        leader: bool = False,
        mismatch: Mapping[str, str] | None = None,
    ):
        self.names = tuple(check_name(plant, n) for n in names)
        sims = sim_settings(robot, plant, change)
        self.team = physics.PhysicsTeam(builds(plant, self.names, change, mismatch), sims, leader=leader)
        self._init_sensors(plant, change)

    def __len__(self) -> int:
        return len(self.names)

    def reset(self, poses: np.ndarray, leader_pose: np.ndarray | None = None) -> None:
        """Every robot at rest at ``poses`` ``(N, 3)`` (and the leader at ``leader_pose``)."""
        self.team.reset(poses, leader_pose if self.team.has_leader else None)

    def step(self, u, n_sub: int, dt: float, rng=None, leader_xy=None) -> np.ndarray:
        """Hold wheel commands ``u`` ``(N, 2)`` of every robot for ``n_sub`` steps of ``dt``; ``leader_xy``
        ``(n_sub, 2)`` moves the leader. Returns ``(N, n_sub, 3)`` true poses after each step."""
        return self.team.step(u, n_sub, dt, rng, self.speed_noise_frac, leader_xy if self.team.has_leader else None)

    def measure_hold(self, u: np.ndarray, n_sub: int, dt: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Hold ``u`` ``(N, 2)`` noise-free and measure it: ``(v, omega, last pose)``, see
        :func:`gptd3.robot.physics.hold_measurement` (the mean over the second half of the hold)."""
        poses = self.team.step(u, n_sub, dt)
        v, om = physics.hold_measurement(poses, dt)
        return v, om, poses[:, -1]
