"""Sections ``robot`` and ``plant``: the robots' public geometry, and the hidden "true" plant (each robot's
build, the simulator's settings, the sensor noise).
"""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from gptd3.core.config.base import Fixed, Num, Section


class RobotConfig(Section):
    """Public geometry of the Khepera I differential-drive robot (known to every controller)."""

    wheel_radius_m: Num(gt=0)
    """Wheel radius r (m)."""
    axle_length_m: Num(gt=0)
    """Distance between the wheels L (m)."""
    wheel_limit_rad_s: Num(gt=0)
    """Commanded and realised wheel speeds are clipped to +- this (rad/s); paper 5.1 raises it to 50."""
    body_radius_m: Num(gt=0)
    """Radius of the round body (m): two robots touch when their centres are closer than twice this."""

    @property
    def v_max_m_s(self) -> float:
        """Top linear speed r * wheel_limit (m/s)."""
        return self.wheel_radius_m * self.wheel_limit_rad_s


class RobotBuildConfig(Section):
    """Hidden physical differences of one robot, per wheel ``(left, right)`` where a pair.

    Only :mod:`gptd3.robot.plant` may read these values (a test guards that).
    """

    motor_strength: Fixed(Num(gt=0, le=1.5))
    """Scale of each motor's velocity servo (1.0 nominal, 0.7 = a weak motor): steady speed ~ strength x command."""
    torque_limit_nm: Fixed(Num(gt=0))
    """Motor torque limit (N m)."""
    wheel_friction_nm: Fixed(Num(ge=0))
    """Coulomb friction on the wheel joint (N m): a dead zone of friction / (kv x strength) rad/s."""
    tyre_radius_scale: Fixed(Num(gt=0.5, le=1.5))
    """Tyre radius / nominal radius (0.95 = 5 % worn)."""
    payload_kg: Num(ge=0)
    """Extra mass carried at the chassis centre (kg)."""


class PhysicsConfig(Section):
    """MuJoCo settings and the physical build shared by every robot (see :mod:`gptd3.robot.physics`)."""

    timestep_s: Num(gt=0)
    """MuJoCo timestep (s); must divide scenario.dt_s into whole substeps."""
    body_height_m: Num(gt=0)
    """Chassis height (m)."""
    body_mass_kg: Num(gt=0)
    """Chassis mass without payload (kg)."""
    wheel_mass_kg: Num(gt=0)
    """Mass of one wheel (kg)."""
    wheel_width_m: Num(gt=0)
    """Contact width of the tyre (m)."""
    motor_kv_nm_s: Num(gt=0)
    """Velocity-servo gain kv (N m per rad/s)."""
    back_emf_nm_s: Num(ge=0)
    """Wheel-joint damping standing in for back-EMF (N m per rad/s)."""
    armature_kg_m2: Num(ge=0)
    """Rotor inertia seen through the gearbox (kg m^2)."""
    tyre_friction: Fixed(Num(ge=0), 3)
    """MuJoCo (slide, torsional, rolling) friction of the tyre on the nominal floor."""


class PlantConfig(Section):
    """The "true" plant: hidden robot builds, the simulator and the sensor noise. Never shown to a controller."""

    backend: Literal["mujoco", "kinematic"]
    """The true plant: ``mujoco`` (physics) or ``kinematic`` (the same robots' steady-state wheel map)."""
    speed_noise_frac: Num(ge=0)
    """Std of the Gaussian noise on measured v and omega, as a fraction of the value (0.03 = 3 %); the same
    relative noise disturbs the realised wheel speeds at every step."""
    pose_noise_xy_m: Num(ge=0)
    """Std of the pose-measurement noise on x and y seen by controllers on the plant backends (m)."""
    pose_noise_theta_rad: Num(ge=0)
    """Std of the heading-measurement noise seen by controllers on the plant backends (rad)."""
    motors: Literal["webots", "torque_limited"]
    """The robots' motors for the whole run: ``webots`` (the paper's Khepera motors: a stiff servo whose torque
    limit is above what tyre traction can use) or ``torque_limited`` (the slow motors of earlier runs: servo
    gain, back-EMF and Coulomb friction / 10, torque limits / 5; see :data:`gptd3.robot.plant.TORQUE_LIMITED`)."""
    chassis: Literal["webots", "casters"]
    """The robots' chassis (the mujoco backend): ``webots`` (Webots' ``Khepera1.proto``: one cylinder whose centre of
    mass hangs below the wheel axle, no casters, its bottom rim the only other contact) or ``casters`` (the
    earlier runs' robot: most of its mass in a low ballast disc, on two casters); see :mod:`gptd3.robot.mjcf`."""
    physics: PhysicsConfig
    """Simulator settings (the mujoco backend)."""
    robots: dict[str, RobotBuildConfig] = Field(min_length=2)
    """Robot name -> its hidden physical build (leader first, then the followers)."""
