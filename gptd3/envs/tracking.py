"""``TrackingEnv``: one follower tracking a moving target (stage 1), as a Gymnasium environment.

One ``step`` is one control step: the action is held for ``control_every`` physics steps (5 Hz at
dt = 0.01 s). Action ``a in [-1, 1]^2`` is scaled to ``(u_x, u_y) = action_range * a`` and mixed to wheel
commands ``u_l = u_x - u_y``, ``u_r = u_x + u_y``, clipped to the wheel limit (docs/method.md, "The scenario").

Observation (the six TD3_1 inputs; docs/method.md, "Reading the paper's formulas"), normalised by
``stage1.observation``::

    [e_x, sum e_x, delta e_x, e_y, sum e_y, delta e_y]

with ``(e_x, e_y)`` the target in the robot frame of the *measured* pose, sums over control steps and
one-control-step changes. Rewards and metrics use the true pose.

The step info also carries the robot's twist measured over the last control period (``v_meas``,
``omega_meas``; zero at the start, at rest), measured as stage 01 measures a sample: what a planner on a
state-aware GP starts its rollouts from. Its sensor noise comes from a generator of its own, seeded from
the episode's, so that measuring it leaves every other random draw of the episode as it was.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from gptd3.control.laws import Kanayama, Residual
from gptd3.core.config import (
    KanayamaConfig,
    ObservationConfig,
    PathConfig,
    PlantConfig,
    RandomisationConfig,
    RewardConfig,
    RobotConfig,
    ScenarioConfig,
    StartDistribution,
)
from gptd3.envs.dynamics import Dynamics, make_dynamics
from gptd3.envs.rewards import StepErrors, dual_layer_reward
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.kinematics import mix, to_robot_frame, wrap_angle
from gptd3.robot.scenario import Trajectory, path_trajectory, sample_path, slot_trajectory, stage1_target

OBS_LABELS = ("e_x", "sum_e_x", "delta_e_x", "e_y", "sum_e_y", "delta_e_y")
VALIDATION_SEED = 10_000  # validation episodes use seeds 10000, 10001, ...


def twist_generator(rng_state: dict) -> np.random.Generator:
    """The generator of an episode's twist-sensor noise, seeded from the state of the episode's generator at
    reset without drawing from it."""
    return np.random.default_rng([int(rng_state["state"]["state"]), 1])


def period(start: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """The poses a control period's twist is measured on: ``(B, n_sub, 3)`` after each physics step, with the
    start pose ``(B, 3)`` in front when a period has a single step."""
    return poses if poses.shape[1] >= 2 else np.concatenate([start[:, None], poses], axis=1)


class ErrorTracker:
    """Running robot-frame errors, their sums and changes for B robots (the TD3_1 and PID inputs)."""

    def __init__(self, ocfg: ObservationConfig, batch: int = 1) -> None:
        self.scale = np.array(
            [ocfg.error_scale_m, ocfg.sum_scale_m, ocfg.delta_scale_m] * 2, dtype=float
        )  # layout of OBS_LABELS
        self.clip = ocfg.clip
        self.batch = batch
        self.reset()

    def reset(self) -> None:
        self.prev = None
        self.sums = np.zeros((self.batch, 2))

    def update(self, measured_pose: np.ndarray, target_pos: np.ndarray) -> np.ndarray:
        """Advance one control step. Returns the raw (unnormalised) inputs ``(B, 6)``."""
        e = to_robot_frame(measured_pose, target_pos)  # (B, 2)
        delta = np.zeros_like(e) if self.prev is None else e - self.prev
        self.prev = e
        self.sums = self.sums + e
        return np.stack([e[:, 0], self.sums[:, 0], delta[:, 0], e[:, 1], self.sums[:, 1], delta[:, 1]], axis=-1)

    def normalise(self, raw: np.ndarray) -> np.ndarray:
        """Raw inputs -> the policy's observation, float32, clipped."""
        return np.clip(raw / self.scale, -self.clip, self.clip).astype(np.float32)


def sample_start(dist: StartDistribution, rng: np.random.Generator) -> np.ndarray:
    """A random start pose, rejecting the excluded disc around the untrained test start."""
    cx, cy = dist.exclude_center_m
    for _ in range(10_000):
        x = rng.uniform(*dist.x_range_m)
        y = rng.uniform(*dist.y_range_m)
        if np.hypot(x - cx, y - cy) > dist.exclude_radius_m:
            return np.array([x, y, rng.uniform(-np.pi, np.pi)])
    raise ValueError("stage1.train_starts: the excluded disc covers the whole start box")


@dataclass
class Trace:
    """Everything an evaluated episode did, for metrics and recordings.

    Attributes:
        pose: ``(K+1, 3)`` true poses at every physics step.
        target: ``(K+1, 2)`` target positions.
        e_d: ``(K+1,)`` true distance to the target (m).
        reward: ``(C,)`` reward of each control step.
    """

    pose: list = field(default_factory=list)
    target: np.ndarray | None = None
    reward: list = field(default_factory=list)

    def arrays(self) -> dict[str, np.ndarray]:
        pose = np.concatenate(self.pose, axis=0)
        return {
            "pose": pose,
            "target": self.target,
            "e_d": np.linalg.norm(pose[:, :2] - self.target[: len(pose)], axis=1),
            "reward": np.asarray(self.reward),
        }


@dataclass(frozen=True)
class ControlTask:
    """What every follower's control loop reads of the configuration, in stage 1 and in the formation
    (:func:`gptd3.agents.parts.control_task` picks it out of a Config), so that an environment's signature
    and a training job's fingerprint show what it depends on.

    Attributes:
        scenario: The ``scenario`` section: the leader's paths, the physics step, control period, episode length.
        observation: ``stage1.observation``: the scales and clip of the six tracking inputs.
        action_range: ``stage1.action_range``, TD3_1's (u_x, u_y) range (rad/s per channel).
        wheel_limit_rad_s: ``robot.wheel_limit_rad_s``, where wheel commands are clipped.
    """

    scenario: ScenarioConfig
    observation: ObservationConfig
    action_range: float
    wheel_limit_rad_s: float


@dataclass(frozen=True)
class TrackingTask(ControlTask):
    """What a stage-1 tracking environment reads: the control task and what training draws episodes from
    (:func:`gptd3.agents.parts.tracking_task`).

    Attributes:
        reward: ``stage1.reward`` (an environment may be given another).
        train_starts: ``stage1.train_starts``, the start distribution of training episodes.
        train_robots: ``stage1.train_robots``, the robots an episode draws from by default.
    """

    reward: RewardConfig | None = None
    train_starts: StartDistribution | None = None
    train_robots: tuple[str, ...] = ()


@dataclass(frozen=True)
class ResidualLaw:
    """The residual TD3_1's base law and bound: Kanayama's gains on the robot, ``stage1.residual_bound``."""

    kanayama: KanayamaConfig
    robot: RobotConfig
    bound: float

    def build(self, action_range: float) -> Residual:
        return Residual(Kanayama(self.kanayama, self.robot, action_range), self.bound)


class TrackingEnv(gym.Env):
    """One robot tracking a target trajectory.

    Args:
        task: What the environment reads of the configuration.
        dynamics: Backend (:mod:`gptd3.envs.dynamics`) holding at least ``robots``.
        robots: Robots to sample one of per episode (names in ``dynamics.names``).
        path: Leader path name (default ``scenario.path``).
        start: Fixed start pose ``(x, y, theta)``; None = random from ``stage1.train_starts``.
        slot: Target offset in the leader frame (zero for stage 1).
        reward: Reward settings (default ``task.reward``).
        record: Keep a :class:`Trace` of the episode in ``self.trace``.
        path_family: Draw a new leader path per episode from these ranges (the ``randomised`` variant).
        leader_path: An explicit leader path instead of ``path`` (a validation scenario's).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        task: TrackingTask,
        dynamics: Dynamics,
        robots: Sequence[str] | None = None,
        *,
        path: str | None = None,
        start: Sequence[float] | None = None,
        slot: tuple[float, float] = (0.0, 0.0),
        reward: RewardConfig | None = None,
        record: bool = False,
        path_family: RandomisationConfig | None = None,
        leader_path: PathConfig | None = None,
    ) -> None:
        super().__init__()
        self.path_family = path_family
        self.task = task
        self.dyn = dynamics
        self.robots = tuple(robots or task.train_robots)
        missing = [r for r in self.robots if r not in dynamics.names]
        if missing:
            raise ValueError(f"robots {missing} are not in the dynamics backend ({list(dynamics.names)})")
        self.fixed_start = None if start is None else np.asarray(start, dtype=float)
        self.reward_cfg = reward or task.reward
        self.record = record
        sc = task.scenario
        self.slot = slot
        self._set_target(stage1_target(sc, path) if leader_path is None else path_trajectory(sc, leader_path))
        self.n_sub = sc.control_every
        self.dt = sc.dt_s
        self.max_k = sc.episode_steps
        self.action_range = task.action_range
        self.limit = task.wheel_limit_rad_s
        self.tracker = ErrorTracker(task.observation)
        clip = task.observation.clip
        self.observation_space = gym.spaces.Box(-clip, clip, shape=(6,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        self.pose = np.zeros(3)
        self.k = 0
        self._e_true = np.zeros(2)
        self._twist = np.zeros(2)
        self.robot = self.robots[0]
        self.trace: Trace | None = None

    # ------------------------------------------------------------------ helpers
    def _set_target(self, leader: Trajectory) -> None:
        self.target: Trajectory = slot_trajectory(leader, self.slot, self.task.scenario.dt_s)
        # cumulative path length of the target, for the moved-distance reward term
        seg = np.linalg.norm(np.diff(self.target.pos, axis=0), axis=1)
        self._target_arc = np.concatenate([[0.0], np.cumsum(seg)])

    def _info(self, raw: np.ndarray, measured: np.ndarray) -> dict:
        k = self.k
        tgt = self.target.pos[k]
        e_true = self._e_true
        e_ref = to_robot_frame(measured, tgt)
        return {
            "k": k,
            "robot": self.robot,
            "e_d": float(np.hypot(*(tgt - self.pose[:2]))),
            "e_x": float(e_true[0]),
            "e_y": float(e_true[1]),
            "raw_obs": raw,
            # what a model-based tracking law needs: the reference's heading and velocities at k
            "ref_e_x": float(e_ref[0]),
            "ref_e_y": float(e_ref[1]),
            "ref_e_theta": float(wrap_angle(self.target.heading[k] - measured[2])),
            "ref_v": float(self.target.speed[k]),
            "ref_omega": float(self.target.omega[k]),
            "heading_error": float(wrap_angle(self.target.leader_heading[k] - self.pose[2])),
            "v_meas": float(self._twist[0]),
            "omega_meas": float(self._twist[1]),
        }

    def _observe(self) -> tuple[np.ndarray, dict]:
        measured = self.dyn.observe(self.pose[None], self.np_random)[0]
        raw = self.tracker.update(measured[None], self.target.pos[self.k][None])[0]
        return self.tracker.normalise(raw[None])[0], self._info(raw, measured)

    # ------------------------------------------------------------------ Gymnasium API
    def rng_at_last_reset(self) -> np.random.Generator:
        """The environment's generator as it was when the last episode began (checkpointing)."""
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = self._rng_state_at_reset
        return gen

    def set_rng(self, gen: np.random.Generator) -> None:
        """Replace the generator (resuming from a checkpoint)."""
        self._np_random = gen

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        self._rng_state_at_reset = self.np_random.bit_generator.state
        options = options or {}
        self.robot = options.get("robot") or self.robots[int(self.np_random.integers(len(self.robots)))]
        self._idx = np.array([self.dyn.names.index(self.robot)])
        if self.path_family is not None:  # the randomised variant: a new leader path per episode
            self._set_target(path_trajectory(self.task.scenario, sample_path(self.path_family, self.np_random)))
        start = options.get("start", self.fixed_start)
        self.pose = (
            np.asarray(start, dtype=float).copy()
            if start is not None
            else sample_start(self.task.train_starts, self.np_random)
        )
        self.k = 0
        self._twist = np.zeros(2)
        self._twist_rng = twist_generator(self._rng_state_at_reset)
        if hasattr(self.dyn, "resample"):  # training variants: this episode's GP functions and actuators
            self.dyn.resample(self.np_random)
        self.dyn.reset(self.pose[None], self._idx)
        self._e_true = to_robot_frame(self.pose, self.target.pos[0])  # true robot-frame error at step k
        self.tracker.reset()
        if self.record:
            self.trace = Trace(pose=[self.pose[None].copy()], target=self.target.pos)
        obs, info = self._observe()
        return obs, info

    def step(self, action):
        a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0) * self.action_range
        u = mix(a[0], a[1], self.limit)  # (2,) wheel commands
        k0 = self.k
        prev_pose = self.pose
        e_prev = self._e_true
        poses = self.dyn.rollout(prev_pose[None], u[None], self._idx, self.n_sub, self.dt, self.np_random)[0]
        self.pose = poses[-1]
        self._twist = self.dyn.measure_twist(period(prev_pose[None], poses[None]), self.dt, self._twist_rng)[0]
        self.k = k0 + self.n_sub
        k1 = self.k
        e_now = self._e_true = to_robot_frame(self.pose, self.target.pos[k1])
        path_xy = np.vstack([prev_pose[None, :2], poses[:, :2]])
        errs = StepErrors(
            e_d_prev=float(np.hypot(*e_prev)),
            e_d=float(np.hypot(*e_now)),
            e_x_prev=float(e_prev[0]),
            e_y_prev=float(e_prev[1]),
            e_x=float(e_now[0]),
            e_y=float(e_now[1]),
            dp_follower=float(np.sum(np.linalg.norm(np.diff(path_xy, axis=0), axis=1))),
            dp_target=float(self._target_arc[k1] - self._target_arc[k0]),
            theta=float(wrap_angle(self.target.leader_heading[k1] - self.pose[2])),
            u_norm=float(np.hypot(*u)),
        )
        reward, terms = dual_layer_reward(errs, self.reward_cfg)
        if self.trace is not None:
            self.trace.pose.append(poses)
            self.trace.reward.append(reward)
        obs, info = self._observe()
        info.update(terms)
        info["u_l"], info["u_r"] = float(u[0]), float(u[1])
        truncated = self.k >= self.max_k
        return obs, reward, False, truncated, info


class ResidualTrackingEnv(TrackingEnv):
    """``TrackingEnv`` whose action is a correction to a base law, ``residual`` (Kanayama's: see
    :class:`gptd3.control.laws.Residual`, which :func:`make_tracking_env` gives it): the residual TD3_1 learns in
    it, with the same observation, reward and limits."""

    def __init__(
        self, task: TrackingTask, dynamics: Dynamics, robots: Sequence[str] | None = None, *, residual: Residual, **kw
    ) -> None:
        super().__init__(task, dynamics, robots, **kw)
        self.residual = residual
        self._last_info: dict = {}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, self._last_info = super().reset(seed=seed, options=options)
        return obs, self._last_info

    def step(self, action):
        obs, r, terminated, truncated, info = super().step(self.residual.compose(self._last_info, action))
        self._last_info = info
        return obs, r, terminated, truncated, info


# Training factories: they live in this module (a tracking job's env_factory and validate, so its source and
# import closure are in the job's code digest, gptd3.rl.train.TrainJob.code_modules) because what they
# build decides what training produces, so editing them moves the checkpoint fingerprints.


def make_tracking_env(
    task: TrackingTask,
    robot: RobotConfig,
    plant: PlantConfig | None,
    gp_path: str | None,
    backend: str,
    robots: tuple[str, ...],
    reward: RewardConfig | None = None,
    residual: ResidualLaw | None = None,
    randomisation: RandomisationConfig | None = None,
    **kw,
) -> TrackingEnv:
    """A tracking environment from picklable arguments (what a training job's ``functools.partial`` holds).

    ``backend`` ``gp_randomised`` draws the actuators and a leader path per episode from ``randomisation``
    (``stage1.randomisation``); ``residual`` makes the action a correction to its base law
    (:class:`ResidualTrackingEnv`). ``robot`` and ``plant`` build the nominal or true-plant backends
    (``plant`` may be None for the GP and nominal ones).
    """
    gp_backend = backend.startswith("gp")
    predictor = FastGPPredictor(gp_mod.load_models(gp_path), robots) if gp_backend else None
    if backend == "gp_randomised":
        kw.setdefault("path_family", randomisation)
    dynamics = make_dynamics(backend, robot, plant, robots, predictor, randomisation=randomisation)
    if residual is not None:
        law = residual.build(task.action_range)
        return ResidualTrackingEnv(task, dynamics, robots, residual=law, reward=reward, **kw)
    return TrackingEnv(task, dynamics, robots, reward=reward, **kw)


def validation_return(
    task: TrackingTask,
    robot: RobotConfig,
    plant: PlantConfig | None,
    gp_path: str | None,
    backend: str,
    robots: tuple[str, ...],
    reward: RewardConfig | None,
    episodes: int,
    model,
    residual: ResidualLaw | None = None,
    randomisation: RandomisationConfig | None = None,
) -> float:
    """Model selection score: mean return of ``episodes`` (``stage1.validation_episodes``) fixed episodes from
    random training-distribution starts (so never the untrained test start) on the training backend."""
    env = make_tracking_env(task, robot, plant, gp_path, backend, robots, reward, residual, randomisation)
    total = 0.0
    for i in range(episodes):
        obs, _ = env.reset(seed=VALIDATION_SEED + i)
        done = False
        while not done:
            action, _ = model.predict(obs, deterministic=True)
            obs, r, terminated, truncated, _ = env.step(action)
            total += float(r)
            done = terminated or truncated
    return total / episodes
