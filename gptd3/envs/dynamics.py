"""Dynamics backends an environment can run on, behind one interface.

* ``gp``: the fitted GP posterior mean, the paper's noise-free virtual environment.
* ``gp_posterior`` / ``gp_randomised``: what the TD3_1 training variants train in (one GP posterior
  function per episode, and randomised actuators: :class:`TrainingGPDynamics`).
* ``mujoco``: the physics plant (:class:`~gptd3.robot.plant.PhysicsPlant`): it holds the robots' state (wheel
  and body velocities carry over from one control step to the next), with relative noise on the wheel
  set-points at every step and pose-measurement noise on what the controller observes.
* ``kinematic``: the same robots' steady-state wheel map (:class:`~gptd3.robot.plant.TruePlant`), with relative
  noise on the realised v, omega at every step (slip) and the same pose-measurement noise.
* ``plant``: the true plant of this run, i.e. whichever of the two ``plant.backend`` names.
* ``nominal``: ideal kinematics (commanded = realised wheel speed), the "no model learning" ablation.

A backend maps wheel commands held for ``n_sub`` physics steps to the true poses after each step, and a
true pose to what the controller measures. Stateless backends integrate from the pose they are given;
a stateful one (``stateful = True``) is put at its start poses by :meth:`Dynamics.reset` and then
continues from its own state, and drives all of its robots together. The GP backends of a state-aware
GP (``gp.inputs: command_and_twist``) still integrate from the pose they are given, but carry each
robot's twist from one control period to the next (the GP's input): :meth:`Dynamics.reset` puts the
robots of the batch at rest, and every rollout continues that batch.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Protocol

import numpy as np

from gptd3.core.config import PlantChange, PlantConfig, RandomisationConfig, RobotConfig
from gptd3.models.predictor import FastGPPredictor, PosteriorSample
from gptd3.robot.kinematics import integrate_substeps, wheels_to_twist
from gptd3.robot.physics import hold_measurement
from gptd3.robot.plant import NO_CHANGE, PhysicsPlant, TruePlant

BACKENDS = ("gp", "gp_posterior", "gp_randomised", "plant", "mujoco", "kinematic", "nominal")
PLANT_BACKENDS = ("mujoco", "kinematic")


NOISY = ("plant", "mujoco", "kinematic")
"""Backends with noise: evaluated over several noise realisations."""


def evaluated_backends(plant: PlantConfig) -> tuple[str, ...]:
    """The backends every controller is evaluated on: the GP models, the true plant and, when the true
    plant is the physics, also its kinematic counterpart (so the change of plant shows claim by claim)."""
    return ("gp", "plant", "kinematic") if plant.backend == "mujoco" else ("gp", "plant")


class Dynamics(Protocol):
    """What an environment needs from a backend; ``idx`` indexes ``names``."""

    names: tuple[str, ...]
    stateful: bool

    def reset(self, pose: np.ndarray, idx: np.ndarray, leader_pose: np.ndarray | None = None) -> None:
        """Start an episode with robots ``idx`` at rest at poses ``(B, 3)`` (and the leader, if any)."""
        ...

    def rollout(
        self, pose: np.ndarray, u: np.ndarray, idx: np.ndarray, n_sub: int, dt: float, rng, leader_xy=None
    ) -> np.ndarray:
        """``(B, 3)`` poses, ``(B, 2)`` wheel commands -> ``(B, n_sub, 3)`` true poses; ``leader_xy``
        ``(n_sub, 2)`` is where the leader is after each step (only a physical scene uses it)."""
        ...

    def observe(self, pose: np.ndarray, rng) -> np.ndarray:
        """True poses -> measured poses (same shape)."""
        ...

    def measure_twist(self, poses: np.ndarray, dt: float, rng) -> np.ndarray:
        """``(B, n_sub, 3)`` true poses of a control period -> the twist ``(B, 2)`` measured on it as stage 01
        measures a sample (:func:`~gptd3.robot.physics.hold_measurement`, with the plant's sensor noise)."""
        ...


def hold_twist(poses: np.ndarray, dt: float) -> np.ndarray:
    """The noise-free stage-01 measurement of each robot's control period ``(B, n_sub, 3)`` -> ``(B, 2)``."""
    return np.stack(hold_measurement(poses, dt), axis=-1)


class Stateless:
    """Base of the backends that integrate from the pose they are given: nothing to reset, no sensor noise
    on the measured twist."""

    stateful = False

    def reset(self, pose, idx, leader_pose=None) -> None:
        return None

    def measure_twist(self, poses, dt, rng=None) -> np.ndarray:
        return hold_twist(poses, dt)


class _SensedTwist:
    """The plants' measured twist: stage 01's measurement with their relative sensor noise."""

    plant: TruePlant | PhysicsPlant

    def measure_twist(self, poses, dt, rng) -> np.ndarray:
        v, om = hold_measurement(poses, dt)
        if rng is not None:
            v, om = self.plant.add_speed_noise(v, om, rng)
        return np.stack([v, om], axis=-1)


def _hold(pose: np.ndarray, v: np.ndarray, om: np.ndarray, n_sub: int, dt: float) -> np.ndarray:
    v = np.repeat(np.asarray(v)[:, None], n_sub, axis=1)
    om = np.repeat(np.asarray(om)[:, None], n_sub, axis=1)
    return integrate_substeps(pose, v, om, dt)


class GPDynamics(Stateless):
    """The GP virtual environment: noise-free posterior means of (v, omega).

    With a state-aware GP (``predictor.n_inputs == 4``) the query is the command and the twist the GP gave
    the robot in the previous control period (zero after :meth:`reset`: at rest).
    """

    def __init__(self, predictor: FastGPPredictor, names: Sequence[str] | None = None) -> None:
        self.predictor = predictor
        self.names = tuple(names or predictor.names)
        self._map = predictor.index(self.names)
        self.twist_input = predictor.n_inputs > 2
        self._prev: np.ndarray | None = None  # (B, 2) the last twist of each robot of the batch

    def reset(self, pose, idx, leader_pose=None) -> None:
        self._prev = np.zeros((len(idx), 2))  # at rest

    def query(self, u: np.ndarray) -> np.ndarray:
        """The GP's inputs for commands ``u`` ``(B, 2)``: the commands, or with a state-aware GP the commands
        and the batch's previous twist."""
        if not self.twist_input:
            return u
        if self._prev is None or len(self._prev) != len(u):
            raise RuntimeError(
                f"{type(self).__name__}: a state-aware GP needs reset(pose, idx) for the batch of {len(u)} "
                "before its first rollout"
            )
        return np.concatenate([u, self._prev], axis=1)

    def rollout(self, pose, u, idx, n_sub, dt, rng=None, leader_xy=None):
        vw = self.predictor.mean(self.query(u), self._map[idx])
        self._prev = vw
        return _hold(pose, vw[:, 0], vw[:, 1], n_sub, dt)

    def measure_twist(self, poses, dt, rng=None) -> np.ndarray:
        """The twist of the last rollout, which its constant-twist arcs measure exactly."""
        return self._prev

    def observe(self, pose, rng=None):
        return pose


class TrainingGPDynamics(GPDynamics):
    """The GP models as the ``posterior`` and ``randomised`` TD3_1 variants train in.

    At every :meth:`resample` (the environment calls it when an episode begins) it draws one function
    from each robot's GP posterior (:class:`~gptd3.models.PosteriorSample`) and, with ``randomisation``, a
    gain per wheel and a command delay: the commands reach the GP multiplied by the gains, and for the
    first ``delay`` physics steps of a control period the previous command's twist stays on. A state-aware
    GP's previous twist is the sampled function's own (the gains act on the command alone).

    Args:
        predictor: The fitted GPs.
        names: Robots.
        randomisation: The ``randomised`` variant's ranges, or None for posterior samples alone.
    """

    def __init__(self, predictor: FastGPPredictor, names: Sequence[str], randomisation=None) -> None:
        super().__init__(predictor, names)
        self.randomisation = randomisation
        self.sample = None
        self.gain = np.ones((len(self.names), 2))
        self.delay = 0

    def measure_twist(self, poses, dt, rng=None) -> np.ndarray:
        """The twist of the last rollout, or with a command delay (two twists in a period) its measurement."""
        return self._prev if self.delay == 0 else hold_twist(poses, dt)

    def resample(self, rng: np.random.Generator) -> None:
        """Draw this episode's GP functions (and actuator, with ``randomisation``)."""
        self.sample = PosteriorSample(self.predictor, rng)
        rz = self.randomisation
        if rz is not None:
            self.gain = rng.uniform(*rz.wheel_gain, size=(len(self.names), 2))
            self.delay = int(rng.integers(rz.delay_steps[0], rz.delay_steps[1] + 1))

    def rollout(self, pose, u, idx, n_sub, dt, rng=None, leader_xy=None):
        if self.sample is None:
            raise RuntimeError("TrainingGPDynamics: call resample(rng) before the first rollout")
        vw = self.sample.mean(self.query(u * self.gain[idx]), self._map[idx])  # (B, 2)
        prev = vw if self._prev is None else self._prev
        d = min(self.delay, n_sub)
        v = np.concatenate([np.repeat(prev[:, None, 0], d, 1), np.repeat(vw[:, None, 0], n_sub - d, 1)], axis=1)
        om = np.concatenate([np.repeat(prev[:, None, 1], d, 1), np.repeat(vw[:, None, 1], n_sub - d, 1)], axis=1)
        self._prev = vw
        return integrate_substeps(pose, v, om, dt)


class ScenarioGPDynamics(TrainingGPDynamics):
    """One fixed draw of what :class:`TrainingGPDynamics` draws per episode: a GP posterior function and a
    gain per wheel and a command delay, the same in every episode (a validation scenario,
    :mod:`gptd3.evaluation.validation`).

    Args:
        predictor: The fitted GPs.
        names: Robots.
        sample: The posterior function.
        gain: ``(len(names), 2)`` wheel gains.
        delay: Command delay (physics steps).
    """

    def __init__(self, predictor: FastGPPredictor, names: Sequence[str], sample: PosteriorSample, gain, delay: int):
        super().__init__(predictor, names)
        self.sample = sample
        self.gain = np.asarray(gain, dtype=float).reshape(len(self.names), 2)
        self.delay = int(delay)

    def resample(self, rng: np.random.Generator) -> None:
        """Nothing to draw: the scenario fixes it."""


class PlantDynamics(_SensedTwist, Stateless):
    """The kinematic true plant with its sensor noise (see :class:`~gptd3.robot.plant.TruePlant`)."""

    def __init__(self, plant: TruePlant) -> None:
        self.plant = plant
        self.names = plant.names

    def rollout(self, pose, u, idx, n_sub, dt, rng, leader_xy=None):
        return self.plant.step(pose, u, n_sub, dt, rng, idx)

    def observe(self, pose, rng):
        return self.plant.observe(pose, rng)


class PhysicsDynamics(_SensedTwist):
    """The MuJoCo plant (see :class:`~gptd3.robot.plant.PhysicsPlant`): stateful, all robots stepped together."""

    stateful = True

    def __init__(self, plant: PhysicsPlant) -> None:
        self.plant = plant
        self.names = plant.names
        self._all = np.arange(len(plant.names))

    def _check(self, idx) -> None:
        if not np.array_equal(np.asarray(idx), self._all):
            raise ValueError(
                f"the mujoco backend steps all of its robots {list(self.names)} together; got robot indices "
                f"{np.asarray(idx).tolist()} (build it for just the robots you drive)"
            )

    def reset(self, pose, idx, leader_pose=None) -> None:
        self._check(idx)
        self.plant.reset(pose, leader_pose)

    def rollout(self, pose, u, idx, n_sub, dt, rng, leader_xy=None):
        self._check(idx)
        return self.plant.step(u, n_sub, dt, rng, leader_xy)

    def observe(self, pose, rng):
        return self.plant.observe(pose, rng)


class NominalDynamics(Stateless):
    """Ideal differential drive: realised wheel speed = command, clipped to the wheel limit."""

    def __init__(self, robot: RobotConfig, names: Sequence[str]) -> None:
        self.robot = robot
        self.names = tuple(names)

    def rollout(self, pose, u, idx, n_sub, dt, rng=None, leader_xy=None):
        w = np.clip(u, -self.robot.wheel_limit_rad_s, self.robot.wheel_limit_rad_s)
        v, om = wheels_to_twist(w[:, 0], w[:, 1], self.robot)
        return _hold(pose, v, om, n_sub, dt)

    def observe(self, pose, rng=None):
        return pose


def make_dynamics(
    backend: str,
    robot: RobotConfig,
    plant: PlantConfig,
    names: Sequence[str],
    predictor: FastGPPredictor | None = None,
    change: PlantChange | None = None,
    leader: bool = False,
    randomisation: RandomisationConfig | None = None,
    mismatch: Mapping[str, str] | None = None,
) -> Dynamics:
    """Build a backend by name for robots ``names``.

    Args:
        backend: One of :data:`BACKENDS` (``plant`` = ``plant.backend``).
        robot: The robot geometry (the nominal model and the plants).
        plant: The plant section (the true plants).
        predictor: The fitted GPs (backend ``gp``).
        change: A change of the true plant (robustness; the plant backends only).
        leader: Put the leader's body in a physical scene (formations).
        randomisation: ``stage1.randomisation``, the actuators drawn per episode (``gp_randomised`` only).
        mismatch: Robot -> the robot whose build it really has, for a ``change`` with ``mismatch``.
    """
    if backend == "plant":
        backend = plant.backend
    change = change or NO_CHANGE
    if backend.startswith("gp"):
        if predictor is None:
            raise ValueError(f"backend {backend!r} needs the fitted GP predictor (models/gp/gp_models.pt)")
        if backend == "gp_posterior":
            return TrainingGPDynamics(predictor, names)
        if backend == "gp_randomised":
            if randomisation is None:
                raise ValueError("backend 'gp_randomised' needs stage1.randomisation")
            return TrainingGPDynamics(predictor, names, randomisation)
        if backend == "gp":
            return GPDynamics(predictor, names)
    if backend == "mujoco":
        return PhysicsDynamics(PhysicsPlant(robot, plant, names, change, leader=leader, mismatch=mismatch))
    if backend == "kinematic":
        return PlantDynamics(TruePlant(robot, plant, names, change, mismatch))
    if backend == "nominal":
        return NominalDynamics(robot, names)
    raise ValueError(f"backend: expected one of {', '.join(BACKENDS)}, got {backend!r}")
