"""The MuJoCo scene of a team of Khepera I robots: the robots' builds, the simulator settings and the MJCF.

Each robot is a free-floating chassis (a primitive cylinder, frame origin on the floor midway between the two
tyre contact lines) with two hinge-jointed primitive-cylinder wheels. Two chassis builds (``SimSettings.chassis``):

* ``webots`` (the default), as Webots' ``Khepera1.proto`` builds it: one cylinder (r 28.5 mm, h 20 mm, bottom
  2 mm above the floor) whose centre of mass is 5 mm up, below the 7.5 mm wheel axle, so that the body hangs
  from the axle like a pendulum; no caster; its own bottom rim is the only contact besides the tyres (after
  about 4 degrees of pitch).
* ``casters``: the earlier runs' robot, most of its mass in a low disc, on two frictionless caster spheres.

Each wheel has a velocity servo (see :mod:`gptd3.robot.physics`). The contact parameters below decide how the
tyres grip, how bodies collide and how stiff the wheel-joint friction is.

Nothing here reads the repository's configuration; callers build :class:`RobotBuild` and :class:`SimSettings`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

UPRIGHT_MAX_TILT_RAD = math.radians(30.0)
"""A chassis whose z-axis is further than this from vertical counts as fallen over."""

_WHEEL_SIDES = (("l", 1.0), ("r", -1.0))
"""Wheel suffix and the sign of its y offset: the left wheel is on the robot's +y side."""

# Collision bit masks: geoms a and b collide when (contype_a & conaffinity_b) or (contype_b & conaffinity_a).
# The floor collides with casters and chassis; chassis collide with each other and with the leader; casters
# only with the floor. Tyres collide with nothing by default: their floor contacts are explicit <pair>s so
# that the tyre-floor friction is exactly tyre_friction * floor_friction_scale (MuJoCo would otherwise take
# the larger of the two geoms' frictions, and scaling the floor down would change nothing).
_FLOOR_BITS = 'contype="1" conaffinity="1"'
_CHASSIS_BITS = 'contype="2" conaffinity="3"'
_CASTER_BITS = 'contype="0" conaffinity="1"'
_LEADER_BITS = 'contype="2" conaffinity="2"'
_RIM_BITS = 'contype="2" conaffinity="2"'
"""The Webots chassis: it touches other chassis and the leader; its floor contact is an explicit <pair>."""
_NO_COLLISION = 'contype="0" conaffinity="0"'

TYRE_SOLREF = (0.005, 1.0)
"""Tyre-floor contact (time constant s, damping ratio). Stiff (2.5 timesteps of 2 ms): with MuJoCo's default
0.02 s the soft friction constraint lets a turning robot creep sideways at ~2 % of its forward speed, and the
tyre sinks ~0.1 mm, shrinking the rolling radius by ~1 %; at 0.005 s the creep is ~0.2 % and the speed is
within 0.1 % of r * wheel speed."""
CHASSIS_SOLREF = (0.005, 1.0)
"""Chassis-chassis contacts: stiff enough that a head-on impact at 0.57 m/s closing speed penetrates ~1 mm
(~6 mm at MuJoCo's default 0.02 s)."""
LEADER_SOLREF = (0.005, 0.5)
"""Leader-robot contacts. The solver does not see a mocap body's velocity, so it treats the moving leader as a
wall standing still, and the contact damping resists the pushed robot's motion away from it: the steady
penetration is about 2 * damping ratio * time constant * leader speed. A damping ratio of 0.5 halves it
(~0.6 mm at 0.2 m/s, ~1 mm at 0.4 m/s) without making the contact bounce (0.1 does)."""
WHEEL_FRICTION_SOLREF = (0.004, 1.0)
"""The wheel joint's Coulomb friction constraint. MuJoCo's friction loss is soft: under a sub-threshold torque
the wheel creeps. With the default 0.02 s it creeps at ~8 % of the command inside the dead zone; at 0.004 s
(two timesteps) at ~2 %."""
WHEEL_FRICTION_SOLIMP = (0.99, 0.99, 0.001)
"""Impedance of the wheel joint's friction constraint: with MuJoCo's default (0.9, 0.95) the stiff servo's
sub-threshold torque made the wheel creep at ~16 % of a command inside the dead zone; at 0.99, ~2 %."""
CASTER_SOLREF = (0.02, 1.0)
"""Caster-floor contacts: softer than the tyres, so that the two casters carry ~7 % of the weight and the tyres
the rest (at the tyres' stiffness the casters would carry ~45 % and halve the traction)."""


RIM_SOLREF = (0.02, 1.0)
"""Webots chassis: its bottom rim on the floor, MuJoCo's default softness (Webots states only its contact's
ERP and CFM, whose MuJoCo counterpart depends on the timestep). Measured on the nominal robot: at the tyres'
0.005 s the rim's impacts, when a full-torque step swings the hanging body onto it, throw the tyres off the
floor for 174 ms of the step test and 17 % of the time under random commands; at 0.02 s for 62 ms and 12 %
(0.05 s and a damping ratio of 3 change little and let the body pitch further)."""
RIM_FRICTION = 1.0
"""Webots chassis: sliding friction of its rim on the nominal floor (Webots' default ``coulombFriction`` 1, the
tyres' value); scaled by ``floor_friction_scale`` like the tyres'."""

WEBOTS_BODY_RADIUS_M = 0.0285
"""Webots' ``Khepera1.proto``: the bounding cylinder's radius (57 mm across; the controllers' spacing,
``robot.body_radius_m``, stays 27.5 mm)."""
WEBOTS_BODY_HEIGHT_M = 0.02
"""Webots' bounding cylinder's height; its centre is 12 mm up, its bottom 2 mm above the floor."""
WEBOTS_COM_Z_M = 0.005
"""Webots' ``centerOfMass``: 5 mm above the floor, 2.5 mm below the wheel axle."""
CHASSIS_BUILDS = ("webots", "casters")
"""The values of ``SimSettings.chassis`` (``plant.chassis``)."""


@dataclass(frozen=True)
class RobotBuild:
    """One robot's hidden physical differences, per wheel (left, right).

    Attributes:
        motor_strength: Scales the velocity servo's set-point gain (1.0 nominal; 0.7 = weak motor): the
            steady-state wheel speed is about ``strength * command``.
        torque_limit_nm: Motor torque limit (N m).
        wheel_friction_nm: Coulomb friction on the wheel joint (MuJoCo ``frictionloss``, N m): a dead zone of
            ``friction / kv`` rad/s.
        tyre_radius_scale: Tyre radius / nominal radius (0.95 = 5 % worn).
        payload_kg: Extra mass on the chassis, at its centre (kg).
    """

    motor_strength: tuple[float, float]
    torque_limit_nm: tuple[float, float]
    wheel_friction_nm: tuple[float, float]
    tyre_radius_scale: tuple[float, float]
    payload_kg: float


@dataclass(frozen=True)
class SimSettings:
    """The public robot build and the simulator settings (the same for every robot).

    Attributes:
        timestep_s: MuJoCo timestep (s); must divide the caller's dt into whole substeps.
        wheel_radius_m: Nominal tyre radius r (m).
        axle_length_m: Distance L between the two tyre contact lines (m).
        wheel_limit_rad_s: Commands are clipped to +- this (rad/s).
        body_radius_m: Chassis radius (m).
        body_height_m: Chassis height (m).
        body_mass_kg: Chassis mass without payload (kg).
        wheel_mass_kg: Mass of one wheel (kg).
        wheel_width_m: Tyre width (m).
        motor_kv_nm_s: Velocity-servo gain kv (N m per rad/s).
        back_emf_nm_s: Wheel-joint damping standing in for back-EMF (N m per rad/s).
        armature_kg_m2: Wheel-joint armature: the rotor inertia seen through the gearbox (kg m^2).
        tyre_friction: MuJoCo (slide, torsional, rolling) friction of the tyre on the nominal floor.
        floor_friction_scale: Multiplies the tyre-floor friction (1.0 nominal, 0.5 = slippery floor).
        chassis: ``webots`` (Webots' geometry: a body hanging below its axle, no casters; it ignores
            ``body_radius_m`` and ``body_height_m`` for the chassis and carries the casters' mass in the body)
            or ``casters`` (the ballast disc on two casters).
    """

    timestep_s: float
    wheel_radius_m: float
    axle_length_m: float
    wheel_limit_rad_s: float
    body_radius_m: float
    body_height_m: float
    body_mass_kg: float
    wheel_mass_kg: float
    wheel_width_m: float
    motor_kv_nm_s: float
    back_emf_nm_s: float
    armature_kg_m2: float
    tyre_friction: tuple[float, float, float]
    floor_friction_scale: float
    chassis: str = "webots"

    def __post_init__(self) -> None:
        if self.chassis not in CHASSIS_BUILDS:
            raise ValueError(f"chassis: expected one of {', '.join(CHASSIS_BUILDS)}, got {self.chassis!r}")


def default_settings() -> SimSettings:
    """The tuned simulator settings.

    * ``timestep_s`` 2 ms: 5 substeps per 0.01 s step with ``implicitfast``, Newton and a pyramidal cone; it
      leaves the stiff 5 ms contacts 2.5 timesteps. Speeds and yaw rates change < 1 % between 1 and 5 ms.
    * Mass 70 g: chassis 58 g, wheels 5 g each, casters 1 g each (the Webots chassis, without casters, weighs
      60 g).
    * ``chassis`` ``webots``: the paper's robot as Webots builds it.
    * ``wheel_width_m`` 1 mm, the contact width of the O-ring tyre. A cylinder touches the floor at its two
      rims, which scrub against each other when the robot turns: 3 mm slows a spin in place by ~9 %, 1 mm by
      ~5 %.
    * ``motor_kv_nm_s`` 1e-3 and ``armature_kg_m2`` 1e-6 (a rotor of ~1.6e-9 kg m^2 behind the 25:1 gearbox):
      the paper's robots are Webots' Khepera I, whose motors take Webots' defaults (``maxTorque`` 10 N m, no
      acceleration limit: the motor's controller reaches the set-point as fast as the torque allows). On a
      70 g robot on 7.5 mm tyres that torque is never the limit; traction is. A servo this stiff (a 3 ms time
      constant on the wheel, armature and half the robot's mass seen through the tyre) with torque limits
      above what traction can use (:func:`nominal_robot`) reaches a 40 rad/s command in ~0.04 s, so a 0.2 s
      hold measures the steady response, as in the paper's data.
    * ``back_emf_nm_s`` 2e-5: a no-load gain ``kv / (kv + damping)`` of 0.98.
    * ``tyre_friction`` (1, 0, 0): rubber on a lab floor; no torsional or rolling friction, because the rim
      pair already resists spinning and MuJoCo's usual 0.005 m torsional coefficient (a 5 mm patch) slows
      turns by 25-45 % and costs ~60 % more time.
    """
    return SimSettings(
        timestep_s=0.002,
        wheel_radius_m=0.0075,
        axle_length_m=0.052,
        wheel_limit_rad_s=50.0,
        body_radius_m=0.0275,
        body_height_m=0.03,
        body_mass_kg=0.058,
        wheel_mass_kg=0.005,
        wheel_width_m=0.001,
        motor_kv_nm_s=1.0e-3,
        back_emf_nm_s=2.0e-5,
        armature_kg_m2=1.0e-6,
        tyre_friction=(1.0, 0.0, 0.0),
        floor_friction_scale=1.0,
        chassis="webots",
    )


def nominal_robot() -> RobotBuild:
    """A robot without hidden differences: full strength, a 5e-3 N m torque limit, a 1 rad/s dead zone.

    Traction needs ~3.7e-3 N m per wheel at the friction limit (mu = 1 on the tyres' ~93 % of the weight:
    ~2.4e-3 N m through the tyre, ~1.3e-3 N m to spin up the armature), so the torque limit lets the tyre's
    grip, not the motor, limit the acceleration. The friction of 1e-3 N m is a dead zone of 1 rad/s at the
    default kv, inside the 0.5-2 rad/s of the kinematic plant's robots.
    """
    return RobotBuild(
        motor_strength=(1.0, 1.0),
        torque_limit_nm=(5.0e-3, 5.0e-3),
        wheel_friction_nm=(1.0e-3, 1.0e-3),
        tyre_radius_scale=(1.0, 1.0),
        payload_kg=0.0,
    )


CASTER_RADIUS_M = 0.003
CASTER_MASS_KG = 0.001
CASTER_OFFSET_FRAC = 0.85
"""Casters sit on the robot's x axis at +- this fraction of the body radius. The robot balances on its axle
and a caster catches it when a motor torque pitches the chassis; the further out the casters, the larger the
torque the robot takes before the tyres unload (0.7 let the stiff motors lift the tyres off the floor)."""
BALLAST_FRAC = 0.6
"""Share of the chassis mass in a thin disc just above its floor plate (batteries, motors and gears sit at
the bottom of a Khepera). A uniform cylinder put the centre of mass at mid-height, 17 mm up, where the
accelerating robot pitched onto a caster and its tyres chattered on and off the floor."""
BALLAST_HALF_HEIGHT_M = 0.002
CHASSIS_CLEARANCE_M = 0.002
"""Gap between the floor and the chassis cylinder's bottom face."""


def _f(x: float) -> str:
    """A float as MJCF text, with enough digits for sub-millimetre geometry."""
    return f"{x:.9g}"


def _caster_chassis_xml(i: int, b: RobotBuild, sim: SimSettings) -> list[str]:
    """The ``casters`` chassis: a cylinder, a ballast disc, two casters and the payload at the centre."""
    h, rb = sim.body_height_m, sim.body_radius_m
    zc = CHASSIS_CLEARANCE_M + h / 2
    cx = CASTER_OFFSET_FRAC * rb
    caster = (
        f'type="sphere" size="{_f(CASTER_RADIUS_M)}" mass="{_f(CASTER_MASS_KG)}" condim="1" friction="0 0 0" '
        f'priority="1" solref="{_f(CASTER_SOLREF[0])} {_f(CASTER_SOLREF[1])}" {_CASTER_BITS}'
    )
    parts = [
        f'<geom name="r{i}_chassis" type="cylinder" size="{_f(rb)} {_f(h / 2)}" pos="0 0 {_f(zc)}" '
        f'mass="{_f(sim.body_mass_kg * (1 - BALLAST_FRAC))}" '
        f'solref="{_f(CHASSIS_SOLREF[0])} {_f(CHASSIS_SOLREF[1])}" {_CHASSIS_BITS} rgba=".3 .5 .8 1"/>',
        f'<geom name="r{i}_ballast" type="cylinder" size="{_f(0.8 * rb)} {_f(BALLAST_HALF_HEIGHT_M)}" '
        f'pos="0 0 {_f(CHASSIS_CLEARANCE_M + BALLAST_HALF_HEIGHT_M)}" mass="{_f(sim.body_mass_kg * BALLAST_FRAC)}" '
        f'{_NO_COLLISION} rgba=".3 .5 .8 1"/>',
        f'<geom name="r{i}_caster_f" pos="{_f(cx)} 0 {_f(CASTER_RADIUS_M)}" {caster}/>',
        f'<geom name="r{i}_caster_b" pos="{_f(-cx)} 0 {_f(CASTER_RADIUS_M)}" {caster}/>',
    ]
    if b.payload_kg > 0:
        # A small box at the chassis centre: extra mass without changing the collision shape.
        parts.append(
            f'<geom name="r{i}_payload" type="box" size=".005 .005 .005" pos="0 0 {_f(zc)}" '
            f'mass="{_f(b.payload_kg)}" {_NO_COLLISION} rgba=".8 .4 .2 1"/>'
        )
    return parts


def _webots_chassis_xml(i: int, b: RobotBuild, sim: SimSettings) -> list[str]:
    """The ``webots`` chassis: one cylinder whose centre of mass hangs below the axle (an explicit inertial: the
    uniform cylinder's inertia about Webots' centre of mass), the payload a point mass at that centre."""
    r, h = WEBOTS_BODY_RADIUS_M, WEBOTS_BODY_HEIGHT_M
    body = sim.body_mass_kg + 2 * CASTER_MASS_KG  # the casters' mass in the body: 70 g in all, as the casters build
    ixx, izz = body * (3 * r**2 + h**2) / 12, body * r**2 / 2
    parts = [
        f'<inertial pos="0 0 {_f(WEBOTS_COM_Z_M)}" mass="{_f(body + b.payload_kg)}" '
        f'diaginertia="{_f(ixx)} {_f(ixx)} {_f(izz)}"/>',
        f'<geom name="r{i}_chassis" type="cylinder" size="{_f(r)} {_f(h / 2)}" '
        f'pos="0 0 {_f(CHASSIS_CLEARANCE_M + h / 2)}" solref="{_f(CHASSIS_SOLREF[0])} {_f(CHASSIS_SOLREF[1])}" '
        f'{_RIM_BITS} rgba=".3 .5 .8 1"/>',
    ]
    if b.payload_kg > 0:
        # Only a marker: the inertial above carries the payload's mass.
        parts.append(
            f'<geom name="r{i}_payload" type="box" size=".005 .005 .005" pos="0 0 {_f(WEBOTS_COM_Z_M)}" '
            f'{_NO_COLLISION} rgba=".8 .4 .2 1"/>'
        )
    return parts


def _robot_xml(i: int, b: RobotBuild, sim: SimSettings) -> str:
    """The MJCF body of robot ``r{i}`` (chassis, casters where built, payload, two wheels), at the origin."""
    fric_ref = f"{_f(WHEEL_FRICTION_SOLREF[0])} {_f(WHEEL_FRICTION_SOLREF[1])}"
    fric_imp = " ".join(_f(x) for x in WHEEL_FRICTION_SOLIMP)
    chassis = _webots_chassis_xml if sim.chassis == "webots" else _caster_chassis_xml
    parts = [f'<body name="r{i}">', f'<freejoint name="r{i}_root"/>', *chassis(i, b, sim)]
    for k, (side, sign) in enumerate(_WHEEL_SIDES):
        # Each axle is mounted at its own tyre's radius so that a worn tyre still touches the floor at rest;
        # the real robot would tilt by < 0.5 degree instead, which we neglect.
        rw = sim.wheel_radius_m * b.tyre_radius_scale[k]
        parts += [
            f'<body name="r{i}_w{side}" pos="0 {_f(sign * sim.axle_length_m / 2)} {_f(rw)}">',
            f'<joint name="r{i}_j{side}" type="hinge" axis="0 1 0" damping="{_f(sim.back_emf_nm_s)}" '
            f'frictionloss="{_f(b.wheel_friction_nm[k])}" solreffriction="{fric_ref}" solimpfriction="{fric_imp}" '
            f'armature="{_f(sim.armature_kg_m2)}"/>',
            f'<geom name="r{i}_t{side}" type="cylinder" size="{_f(rw)} {_f(sim.wheel_width_m / 2)}" '
            f'zaxis="0 1 0" mass="{_f(sim.wheel_mass_kg)}" {_NO_COLLISION} rgba=".1 .1 .1 1"/>',
            "</body>",
        ]
    parts.append("</body>")
    return "\n".join(parts)


def _actuators_xml(i: int, b: RobotBuild, sim: SimSettings) -> str:
    """Two velocity servos: force = kv * strength * ctrl - kv * qvel, clipped to the torque limit."""
    kv = sim.motor_kv_nm_s
    return "\n".join(
        f'<general name="r{i}_m{side}" joint="r{i}_j{side}" gainprm="{_f(kv * b.motor_strength[k])}" '
        f'biastype="affine" biasprm="0 0 {_f(-kv)}" forcelimited="true" '
        f'forcerange="{_f(-b.torque_limit_nm[k])} {_f(b.torque_limit_nm[k])}"/>'
        for k, (side, _) in enumerate(_WHEEL_SIDES)
    )


def _pairs_xml(i: int, sim: SimSettings) -> str:
    """Explicit tyre-floor contacts with friction tyre_friction * floor_friction_scale."""
    s, t, r = (sim.floor_friction_scale * f for f in sim.tyre_friction)
    # Only pay for the friction dimensions in use: condim 3 (sliding), 4 (+ torsional) or 6 (+ rolling).
    condim = 6 if r > 0 else 4 if t > 0 else 3
    ref = f"{_f(TYRE_SOLREF[0])} {_f(TYRE_SOLREF[1])}"
    pairs = [
        f'<pair geom1="floor" geom2="r{i}_t{side}" condim="{condim}" solref="{ref}" '
        f'friction="{_f(s)} {_f(s)} {_f(t)} {_f(r)} {_f(r)}"/>'
        for side, _ in _WHEEL_SIDES
    ]
    if sim.chassis == "webots":
        # The hanging body's rim on the floor, with its own friction and softness (not a mix with the floor's).
        rim = RIM_FRICTION * sim.floor_friction_scale
        pairs.append(
            f'<pair geom1="floor" geom2="r{i}_chassis" condim="3" solref="{_f(RIM_SOLREF[0])} {_f(RIM_SOLREF[1])}" '
            f'friction="{_f(rim)} {_f(rim)} 0 0 0"/>'
        )
    return "\n".join(pairs)


def mjcf(robots: Sequence[RobotBuild], sim: SimSettings, leader: bool = False) -> str:
    """The MJCF of one scene.

    Args:
        robots: One build per robot; robot ``i`` is body ``r{i}``.
        sim: The shared build and simulator settings.
        leader: Add a robot-sized mocap body ``leader`` (kinematic: the caller moves it; robots can touch it).

    Returns:
        The MJCF text: a floor, robots ``r0..r{N-1}`` (free joint on the chassis, two hinge-jointed cylinder
        wheels with motors, frictionless caster spheres on the ``casters`` chassis) and optionally the leader.
    """
    bodies = [_robot_xml(i, b, sim) for i, b in enumerate(robots)]
    if leader:
        h = sim.body_height_m
        bodies.append(
            f'<body name="leader" mocap="true"><geom name="leader_chassis" type="cylinder" '
            f'size="{_f(sim.body_radius_m)} {_f(h / 2)}" pos="0 0 {_f(CHASSIS_CLEARANCE_M + h / 2)}" '
            # Priority 2: this geom's friction and solref decide its contacts, not a mix with the robot's.
            f'priority="2" friction="1 0.005 0.0001" solref="{_f(LEADER_SOLREF[0])} {_f(LEADER_SOLREF[1])}" '
            f'{_LEADER_BITS} rgba=".8 .2 .2 1"/></body>'
        )
    body_text = "\n".join(bodies)
    actuators = "\n".join(_actuators_xml(i, b, sim) for i, b in enumerate(robots))
    pairs = "\n".join(_pairs_xml(i, sim) for i in range(len(robots)))
    # The floor geom's own friction only matters for a chassis that falls over; the tyres use the <pair>s.
    floor_friction = _f(sim.floor_friction_scale * sim.tyre_friction[0])
    return f"""<mujoco model="khepera_team">
<option timestep="{_f(sim.timestep_s)}" integrator="implicitfast" cone="pyramidal" solver="Newton"
        iterations="20" ls_iterations="10"/>
<worldbody>
<geom name="floor" type="plane" size="10 10 0.1" friction="{floor_friction}" {_FLOOR_BITS} rgba=".9 .9 .9 1"/>
{body_text}
</worldbody>
<contact>
{pairs}
</contact>
<actuator>
{actuators}
</actuator>
</mujoco>
"""
