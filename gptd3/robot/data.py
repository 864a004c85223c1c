"""Stage 01: sensor data from the true plant (paper 5.2).

Per robot, ``n_samples`` wheel commands are drawn uniform in the command square and driven one after the
other, each held for ``hold_s`` seconds (one control period). The measured ``v``, ``omega`` of a sample
carry the relative Gaussian sensor noise on top of what the robot did:

* on the physics plant (``mujoco``) the robot accelerates during the hold, from wherever the previous
  command left it; a sample is the mean forward speed and yaw rate over the *second half* of the hold
  (:func:`gptd3.robot.physics.hold_measurement`), when the motors are near their new set-points;
* on the ``kinematic`` plant the robot moves at its steady-state twist for the whole hold.

A separate, noise-free test set on a regular grid of commands measures GP accuracy. On the physics plant
its commands are driven the same way, one after the other in a fixed random order, and measured the same
way, so that it contains the transients the training samples contain. Beside it, each command's *steady*
response (held from rest for :data:`STEADY_HOLDS` holds, measured on the last) says how much of the GP's
error is the previous command's transient, which no map of the current command alone can predict.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from gptd3.core.config import DataConfig, PlantChange, PlantConfig, RobotConfig
from gptd3.robot import physics
from gptd3.robot.mjcf import CHASSIS_BUILDS
from gptd3.robot.plant import NO_CHANGE, PhysicsPlant, TruePlant, builds, robot_names, sim_settings

SAMPLE_COLUMNS = (
    "robot",
    "sample",
    "t_s",
    "u_l",
    "u_r",
    "v_prev",
    "omega_prev",
    "v_meas",
    "omega_meas",
    "x",
    "y",
    "theta",
)
TEST_COLUMNS = (
    "robot",
    "u_l",
    "u_r",
    "v_prev",
    "omega_prev",
    "v_true",
    "omega_true",
    "v_steady",
    "omega_steady",
    "noise_var_v",
    "noise_var_omega",
)
STEADY_HOLDS = 2
"""The steady response of a command: measured on the last of this many holds of it, from rest."""


@dataclass(frozen=True)
class Rig:
    """What the stage-01 protocol reads: the robot geometry, the plant, the protocol's own settings and the
    physics step (the ``robot``, ``plant`` and ``data`` sections and ``scenario.dt_s``; the stages build it)."""

    robot: RobotConfig
    plant: PlantConfig
    data: DataConfig
    dt_s: float

    @property
    def robot_names(self) -> tuple[str, ...]:
        """Every robot of the plant, in params.yaml order (leader first)."""
        return robot_names(self.plant)

    def physics(self, name: str, change: PlantChange = NO_CHANGE) -> PhysicsPlant:
        return PhysicsPlant(self.robot, self.plant, [name], change)

    def kinematic(self, name: str, change: PlantChange = NO_CHANGE) -> TruePlant:
        return TruePlant(self.robot, self.plant, [name], change)


def previous(x: np.ndarray) -> np.ndarray:
    """The value of the sample before each one, in the order they were driven: 0 before the first (every
    sequence starts at rest). A sample's ``v_prev``, ``omega_prev`` is the twist measured on the hold before
    it, the state a GP of ``gp.inputs: command_and_twist`` conditions on."""
    x = np.asarray(x, dtype=float)
    return np.concatenate([[0.0], x[:-1]])


def drive(
    rig: Rig, name: str, u: np.ndarray, change: PlantChange = NO_CHANGE
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Drive robot ``name`` (as ``change`` leaves it) through commands ``u`` ``(n, 2)`` from rest at the
    origin, each held for ``data.hold_s``; returns the noise-free measured ``v``, ``omega`` ``(n,)`` and the
    pose ``(n, 3)`` at the end of each hold."""
    dt = rig.dt_s
    n_sub = max(1, round(rig.data.hold_s / dt))
    v, om, poses = np.empty(len(u)), np.empty(len(u)), np.empty((len(u), 3))
    if rig.plant.backend == "mujoco":
        plant = rig.physics(name, change)
        plant.reset(np.zeros((1, 3)))
        for k in range(len(u)):
            vk, omk, pk = plant.measure_hold(u[k : k + 1], n_sub, dt)
            v[k], om[k], poses[k] = vk[0], omk[0], pk[0]
        return v, om, poses
    kin = rig.kinematic(name, change)
    v, om = kin.twist(u)
    pose = np.zeros((1, 3))
    for k in range(len(u)):
        pose = kin.step(pose, u[k : k + 1], n_sub, dt, None)[:, -1]
        poses[k] = pose[0]
    return v, om, poses


def _steady(rig: Rig, name: str, u: np.ndarray, change: PlantChange = NO_CHANGE) -> tuple[np.ndarray, np.ndarray]:
    """Each command's steady response: held from rest for :data:`STEADY_HOLDS` holds, the last measured."""
    if rig.plant.backend != "mujoco":
        return rig.kinematic(name, change).twist(u)
    dt = rig.dt_s
    n_sub = max(1, round(rig.data.hold_s / dt))
    plant = rig.physics(name, change)
    v, om = np.empty(len(u)), np.empty(len(u))
    for k in range(len(u)):
        plant.reset(np.zeros((1, 3)))
        for _ in range(STEADY_HOLDS - 1):
            plant.step(u[k : k + 1], n_sub, dt)
        vk, omk, _ = plant.measure_hold(u[k : k + 1], n_sub, dt)
        v[k], om[k] = vk[0], omk[0]
    return v, om


def robot_samples(
    rig: Rig, name: str, rng: np.random.Generator, n: int | None = None, change: PlantChange = NO_CHANGE
) -> pd.DataFrame:
    """``n`` (default ``data.n_samples``) noisy samples of robot ``name`` by the stage-01 protocol, on the
    robot as ``change`` leaves it (the adapt stage's new data); commands and sensor noise from ``rng``."""
    d = rig.data
    n = d.n_samples if n is None else n
    noise = rig.kinematic(name)  # the sensor model (the same on both plants)
    hold = max(1, round(d.hold_s / rig.dt_s)) * rig.dt_s
    u = rng.uniform(-d.command_limit_rad_s, d.command_limit_rad_s, size=(n, 2))
    v, om, poses = drive(rig, name, u, change)
    v_meas, om_meas = noise.add_speed_noise(v, om, rng)
    return pd.DataFrame(
        {
            "robot": name,
            "sample": np.arange(n),
            "t_s": (np.arange(n) + 1) * hold,
            "u_l": u[:, 0],
            "u_r": u[:, 1],
            "v_prev": previous(v_meas),
            "omega_prev": previous(om_meas),
            "v_meas": v_meas,
            "omega_meas": om_meas,
            "x": poses[:, 0],
            "y": poses[:, 1],
            "theta": poses[:, 2],
        }
    )


def synthesize_samples(rig: Rig) -> pd.DataFrame:
    """Noisy training samples for every robot (columns :data:`SAMPLE_COLUMNS`)."""
    rng = np.random.default_rng(rig.data.seed)
    return pd.concat([robot_samples(rig, name, rng) for name in rig.robot_names], ignore_index=True)


def command_grid(data: DataConfig, n: int | None = None) -> np.ndarray:
    """Centres of an ``n x n`` grid over the command square, shape ``(n*n, 2)``."""
    n = n or data.test_grid_n
    lim = data.command_limit_rad_s
    edges = np.linspace(-lim, lim, n + 1)
    c = (edges[:-1] + edges[1:]) / 2.0
    ul, ur = np.meshgrid(c, c, indexing="ij")
    return np.stack([ul.ravel(), ur.ravel()], axis=-1)


def synthesize_test_set(rig: Rig) -> pd.DataFrame:
    """Noise-free held-out truth on the command grid (columns :data:`TEST_COLUMNS`).

    ``noise_var_*`` is the variance the sensor noise has at that input, (frac * value)^2, so that GP
    errors can be compared with the noise the GP had to filter. The rows are in grid order; on the physics
    plant the robot drives them in the order of a fixed permutation (seeded from ``data.seed``).
    ``*_steady`` is the command's steady response (equal to the truth on the kinematic plant);
    ``*_prev`` is the truth of the command driven before it (0 before the first), so that a GP of the command
    and the previous twist is scored one step ahead on the same sequence.
    """
    u = command_grid(rig.data)
    frac2 = rig.plant.speed_noise_frac**2
    order = np.random.default_rng([rig.data.seed, 1]).permutation(len(u))
    frames = []
    for name in rig.robot_names:
        v, om, v_prev, om_prev = (np.empty(len(u)) for _ in range(4))
        v[order], om[order], _ = drive(rig, name, u[order])
        v_prev[order], om_prev[order] = previous(v[order]), previous(om[order])
        v_st, om_st = _steady(rig, name, u)
        frames.append(
            pd.DataFrame(
                {
                    "robot": name,
                    "u_l": u[:, 0],
                    "u_r": u[:, 1],
                    "v_prev": v_prev,
                    "omega_prev": om_prev,
                    "v_true": v,
                    "omega_true": om,
                    "v_steady": v_st,
                    "omega_steady": om_st,
                    "noise_var_v": frac2 * v**2,
                    "noise_var_omega": frac2 * om**2,
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


MOTOR_CONDITIONS = {"webots": PlantChange(), "torque_limited": PlantChange(motors="torque_limited")}
"""The two motor models every run measures (``plant.motors`` picks the one the run uses)."""
STEP_COMMAND_RAD_S = 40.0
"""The step of :func:`motor_response`: both wheels 0 -> 40 rad/s, the TD3_1 action range (paper 4.3)."""


def motor_response(
    rig: Rig, name: str, change: PlantChange = NO_CHANGE, test: pd.DataFrame | None = None
) -> dict[str, float]:
    """How robot ``name``'s motors serve the paper's data protocol, on the physics plant.

    * ``hold_bias_v`` / ``hold_bias_omega``: mean square of the one-hold sample (driven one after the other
      over the test grid, noise-free) minus the command's steady response, over the mean sensor-noise
      variance: above 1, the previous command's transient is larger than the noise a GP must filter.
    * ``rise_s``, ``reversal_s``, ``peak_accel_m_s2``, ``min_tyre_load_frac``, ``min_tyre_load_static``,
      ``unloaded_s``, ``peak_pitch_deg``: the step response of :func:`gptd3.robot.physics.step_response` at
      :data:`STEP_COMMAND_RAD_S`.
    * ``unloaded_share_random``, ``min_tyre_load_random``, ``peak_pitch_random_deg``: the tyres' loads under
      the data protocol's random commands (``data.n_samples`` commands uniform in the command square, each
      held ``data.hold_s``, from a generator of its own seeded from ``data.seed``), see
      :func:`gptd3.robot.physics.command_loads`.
    * ``steady_vs_kinematic_v`` / ``_omega``: rms of the steady response minus the kinematic map, over the
      rms of the map (the kinematic plant is the physics' steady state).

    ``test``: this robot's rows of :func:`synthesize_test_set` when they were driven with ``change``, so that
    the grid is not driven twice.
    """
    u = command_grid(rig.data)
    if test is None:
        order = np.random.default_rng([rig.data.seed, 1]).permutation(len(u))
        v, om = np.empty(len(u)), np.empty(len(u))
        v[order], om[order], _ = drive(rig, name, u[order], change)
        v_st, om_st = _steady(rig, name, u, change)
    else:
        v, om, v_st, om_st = (test[c].to_numpy() for c in ("v_true", "omega_true", "v_steady", "omega_steady"))
    v_kin, om_kin = rig.kinematic(name, change).twist(u)
    frac2 = rig.plant.speed_noise_frac**2
    sim = sim_settings(rig.robot, rig.plant, change)
    build = builds(rig.plant, [name], change)[0]
    step = physics.step_response(build, sim, STEP_COMMAND_RAD_S)
    lim = rig.data.command_limit_rad_s
    commands = np.random.default_rng([rig.data.seed, 2]).uniform(-lim, lim, size=(rig.data.n_samples, 2))
    loads = physics.command_loads(build, sim, commands, rig.data.hold_s)
    rms = lambda x: float(np.sqrt(np.mean(np.square(x))))  # noqa: E731
    return {
        "hold_bias_v": float(np.mean((v - v_st) ** 2) / np.mean(frac2 * v_st**2)),
        "hold_bias_omega": float(np.mean((om - om_st) ** 2) / np.mean(frac2 * om_st**2)),
        "rise_s": step.rise_s,
        "reversal_s": step.reversal_s,
        "peak_accel_m_s2": step.peak_accel_m_s2,
        "min_tyre_load_frac": step.min_tyre_load_frac,
        "min_tyre_load_static": step.min_tyre_load_static,
        "unloaded_s": step.unloaded_s,
        "peak_pitch_deg": step.peak_pitch_deg,
        "unloaded_share_random": loads["unloaded_share"],
        "min_tyre_load_random": loads["min_tyre_load_static"],
        "peak_pitch_random_deg": loads["peak_pitch_deg"],
        "steady_vs_kinematic_v": rms(v_st - v_kin) / rms(v_kin),
        "steady_vs_kinematic_omega": rms(om_st - om_kin) / rms(om_kin),
    }


def motor_metrics(rig: Rig, test: pd.DataFrame) -> dict[str, dict[str, dict[str, dict[str, float]]]]:
    """:func:`motor_response` of every robot on each of :data:`CHASSIS_BUILDS` under each of
    :data:`MOTOR_CONDITIONS` (``{chassis: {motors: {robot: metrics}}}``; physics plant only, empty on the
    kinematic plant, whose robots have no motors to measure); ``test`` is the run's test set, driven on the
    run's own chassis and motors."""
    if rig.plant.backend != "mujoco":
        return {}
    out = {}
    for chassis in CHASSIS_BUILDS:
        built = replace(rig, plant=rig.plant.model_copy(update={"chassis": chassis}))
        own = chassis == rig.plant.chassis
        out[chassis] = {
            label: {
                name: motor_response(
                    built, name, change, test[test["robot"] == name] if own and label == rig.plant.motors else None
                )
                for name in rig.robot_names
            }
            for label, change in MOTOR_CONDITIONS.items()
        }
    return out
