"""The components of the lower layers, built from the whole configuration.

Below this layer a component takes the sections it reads (a plant the ``robot`` and ``plant`` sections, the
data protocol its :class:`~gptd3.robot.data.Rig`, an environment its task's sections), so that what it
depends on is visible in its signature. The stages, the evaluation and the tables of controllers pick
those sections out of a :class:`~gptd3.core.config.Config` here.
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Sequence
from typing import Any

from gptd3.control.laws import PID, Kanayama, Residual
from gptd3.control.mppi import GPMPPI
from gptd3.core.config import Config, PlantChange, RewardConfig
from gptd3.envs.batch import BatchTrackingEnv
from gptd3.envs.dynamics import Dynamics, make_dynamics
from gptd3.envs.formation import FormationEnv
from gptd3.envs.tracking import (
    ControlTask,
    ResidualLaw,
    ResidualTrackingEnv,
    TrackingEnv,
    TrackingTask,
    make_tracking_env,
    validation_return,
)
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl import adapters
from gptd3.robot.data import Rig
from gptd3.robot.plant import NO_CHANGE, PhysicsPlant, TruePlant


def rig(cfg: Config) -> Rig:
    """The stage-01 data protocol's rig: the robots, the plant, the ``data`` section and the physics step."""
    return Rig(cfg.robot, cfg.plant, cfg.data, cfg.scenario.dt_s)


def kinematic_plant(cfg: Config, names: Sequence[str], change: PlantChange = NO_CHANGE) -> TruePlant:
    """The kinematic true plant of robots ``names`` (with the robustness mismatch pairs for ``change``)."""
    return TruePlant(cfg.robot, cfg.plant, names, change, cfg.evaluate.robustness.mismatch)


def physics_plant(
    cfg: Config, names: Sequence[str], change: PlantChange = NO_CHANGE, leader: bool = False
) -> PhysicsPlant:
    """The physics true plant of robots ``names`` in one scene (with the mismatch pairs for ``change``)."""
    return PhysicsPlant(cfg.robot, cfg.plant, names, change, leader, cfg.evaluate.robustness.mismatch)


def pid(cfg: Config) -> PID:
    """The paper's PID with ``baselines.pid``, the action range and the control period."""
    return PID(cfg.baselines.pid, cfg.stage1.action_range, cfg.scenario.control_dt_s)


def kanayama(cfg: Config) -> Kanayama:
    """Kanayama's law with ``baselines.kanayama``, the robot geometry and the action range."""
    return Kanayama(cfg.baselines.kanayama, cfg.robot, cfg.stage1.action_range)


def residual(cfg: Config) -> Residual:
    """The residual composition on Kanayama's law, bounded by ``stage1.residual_bound``."""
    return Residual(kanayama(cfg), cfg.stage1.residual_bound)


def mppi(cfg: Config, predictor: FastGPPredictor) -> GPMPPI:
    """GP-MPPI with ``baselines.mppi`` on the fitted GPs of ``predictor``."""
    return GPMPPI(cfg.baselines.mppi, cfg.robot, cfg.stage1.action_range, cfg.scenario.control_dt_s, predictor)


def control_task(cfg: Config) -> ControlTask:
    """What every follower's control loop reads: the scenario, ``stage1``'s observation and action range, and
    the wheel limit."""
    s1 = cfg.stage1
    return ControlTask(cfg.scenario, s1.observation, s1.action_range, cfg.robot.wheel_limit_rad_s)


def tracking_task(cfg: Config) -> TrackingTask:
    """What a tracking environment reads: the control task, and ``stage1``'s reward, training starts and
    training robots."""
    s1 = cfg.stage1
    c = control_task(cfg)
    return TrackingTask(
        c.scenario,
        c.observation,
        c.action_range,
        c.wheel_limit_rad_s,
        s1.reward,
        s1.train_starts,
        tuple(s1.train_robots),
    )


def residual_law(cfg: Config) -> ResidualLaw:
    """The residual TD3_1's base law: Kanayama's gains on the robot, bounded by ``stage1.residual_bound``."""
    return ResidualLaw(cfg.baselines.kanayama, cfg.robot, cfg.stage1.residual_bound)


def dynamics(
    backend: str,
    cfg: Config,
    names: Sequence[str],
    predictor: FastGPPredictor | None = None,
    change: PlantChange | None = None,
    leader: bool = False,
) -> Dynamics:
    """:func:`gptd3.envs.dynamics.make_dynamics` with the robot, plant, randomisation and mismatch sections."""
    rz, mismatch = cfg.stage1.randomisation, cfg.evaluate.robustness.mismatch
    return make_dynamics(backend, cfg.robot, cfg.plant, names, predictor, change, leader, rz, mismatch)


def tracking_env(cfg: Config, dyn: Dynamics, robots: Sequence[str] | None = None, **kw: Any) -> TrackingEnv:
    """A tracking environment on ``dyn`` (keyword arguments as :class:`~gptd3.envs.tracking.TrackingEnv`'s)."""
    return TrackingEnv(tracking_task(cfg), dyn, robots, **kw)


def residual_env(
    cfg: Config, dyn: Dynamics, robots: Sequence[str] | None = None, law: Residual | None = None, **kw: Any
) -> ResidualTrackingEnv:
    """The residual TD3_1's environment on ``dyn``: actions correct ``law``'s (default :func:`residual`)."""
    return ResidualTrackingEnv(tracking_task(cfg), dyn, robots, residual=law or residual(cfg), **kw)


def batch_env(
    cfg: Config, dyn: Dynamics, robot: str, starts: Sequence[Sequence[float]], path: str | None = None
) -> BatchTrackingEnv:
    """B tracking episodes of ``robot`` in lockstep on the stateless ``dyn``."""
    return BatchTrackingEnv(tracking_task(cfg), dyn, robot, starts, path)


def formation_dynamics(
    cfg: Config, backend: str, predictor: FastGPPredictor | None = None, change: PlantChange | None = None
) -> Dynamics:
    """The backend of every follower of the formation (with the leader's body in a physical scene)."""
    mismatch = cfg.evaluate.robustness.mismatch
    return adapters.formation_dynamics(cfg.robot, cfg.plant, cfg.formation, backend, predictor, change, mismatch)


def formation_env(cfg: Config, dyn: Dynamics, train: bool = False, **kw: Any) -> FormationEnv:
    """The formation on ``dyn``; ``train`` jitters the starts by ``stage2.train_start_jitter_*`` (keyword
    arguments as :class:`~gptd3.envs.formation.FormationEnv`'s)."""
    if train:
        s2 = cfg.stage2
        kw.setdefault("jitter", (s2.train_start_jitter_m, s2.train_start_jitter_rad))
    return FormationEnv(control_task(cfg), cfg.formation, cfg.stage2, dyn, **kw)


def tracking_factories(
    cfg: Config,
    gp_path: str | None,
    backend: str,
    robots: Sequence[str],
    reward: RewardConfig | None = None,
    residual: bool = False,
) -> tuple[Callable[[], TrackingEnv], Callable[[Any], float]]:
    """A training job's environment factory and validation score, as ``functools.partial`` of the functions of
    :mod:`gptd3.envs.tracking` over exactly the sections they read (so the job's fingerprint holds their values
    and nothing else): the task, the robot, the plant only for a backend that is not a GP, the reward, the
    residual law only for the residual TD3_1 and ``stage1.randomisation`` only for ``gp_randomised``."""
    plant = None if backend.startswith("gp") or backend == "nominal" else cfg.plant
    law = residual_law(cfg) if residual else None
    rz = cfg.stage1.randomisation if backend == "gp_randomised" else None
    args = (tracking_task(cfg), cfg.robot, plant, gp_path, backend, tuple(robots))
    env = functools.partial(make_tracking_env, *args, reward, law, rz)
    episodes = cfg.stage1.validation_episodes
    val = functools.partial(validation_return, *args, reward, episodes, residual=law, randomisation=rz)
    return env, val


def make_env(
    cfg: Config,
    gp_path: str | None,
    backend: str,
    robots: Sequence[str],
    reward: RewardConfig | None = None,
    residual: bool = False,
) -> TrackingEnv:
    """A training environment as a job builds it (:func:`tracking_factories`), built now."""
    return tracking_factories(cfg, gp_path, backend, robots, reward, residual)[0]()


def formation_sections(cfg: Config) -> tuple:
    """The leading arguments of :func:`gptd3.rl.adapters.make_formation_vec` (a formation job's factory): the
    followers' control task, the ``formation`` and ``stage2`` sections, the robot, and no plant (jobs train
    in the GP models)."""
    return control_task(cfg), cfg.formation, cfg.stage2, cfg.robot, None
