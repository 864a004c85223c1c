"""Typed, validated configuration loaded from ``params.yaml``.

``params.yaml`` is the single source of every number in the pipeline. It is read with
``yaml.safe_load`` into frozen dataclasses, one per section. Every field is required (there are no
defaults hidden in code); an unknown key, a missing key, a wrong type or an out-of-range value raises
:class:`ConfigError` with a one-line message naming the file, the dotted key and what was expected.

Profiles: ``params.yaml`` may hold ``profiles: {NAME: {section: {key: value}}}``. A profile is a nested
override of budgets only (sample counts, training steps, seeds); it is merged over the defaults before
validation, so it cannot introduce unknown keys either. ``profile="auto"`` picks ``smoke`` when the
``CI`` environment variable is set and ``default`` otherwise.
"""

from __future__ import annotations

import copy
import dataclasses
import json
import os
import types
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import yaml

ROBOT_NAMES_HINT = "a robot listed under plant.robots"


class ConfigError(ValueError):
    """A one-line, human-readable configuration error (file, key, expectation)."""


def _c(doc: str = "", **bounds: float) -> Any:
    """Dataclass field with bounds metadata (``gt``, ``ge``, ``lt``, ``le``)."""
    return field(metadata={"doc": doc, **bounds})


# --------------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class RobotConfig:
    """Public geometry of the Khepera I differential-drive robot (known to every controller)."""

    wheel_radius_m: float = _c(gt=0)
    """Wheel radius r (m)."""
    axle_length_m: float = _c(gt=0)
    """Distance between the wheels L (m)."""
    wheel_limit_rad_s: float = _c(gt=0)
    """Commanded and realised wheel speeds are clipped to +- this (rad/s); paper 5.1 raises it to 50."""

    @property
    def v_max_m_s(self) -> float:
        """Top linear speed r * wheel_limit (m/s)."""
        return self.wheel_radius_m * self.wheel_limit_rad_s


@dataclass(frozen=True)
class ActuatorConfig:
    """Hidden actuator map of one robot, per wheel ``(left, right)``.

    ``w = k * sign(u) * max(|u| - d, 0) * (1 - b * |u| / u_limit)``, then clipped to the wheel limit.
    Only :mod:`gptd3.plant` may read these values.
    """

    gain: tuple[float, float] = _c(gt=0, le=1.5)
    """Per-wheel gain k (wear, battery), dimensionless."""
    dead_zone_rad_s: tuple[float, float] = _c(ge=0)
    """Per-wheel dead zone d (rad/s)."""
    sag: tuple[float, float] = _c(ge=0, lt=1)
    """Per-wheel sag b: relative loss at full command, dimensionless."""


@dataclass(frozen=True)
class PlantConfig:
    """The "true" plant: hidden actuator maps and sensor noise. Never shown to a controller."""

    speed_noise_frac: float = _c(ge=0)
    """Std of the Gaussian noise on measured v and omega, as a fraction of the value (0.03 = 3 %)."""
    pose_noise_xy_m: float = _c(ge=0)
    """Std of the pose-measurement noise on x and y seen by controllers on the plant backend (m)."""
    pose_noise_theta_rad: float = _c(ge=0)
    """Std of the heading-measurement noise seen by controllers on the plant backend (rad)."""
    robots: dict[str, ActuatorConfig] = _c()
    """Robot name -> its hidden actuator map (leader first, then the followers)."""


@dataclass(frozen=True)
class DataConfig:
    """Stage 01: sensor-data synthesis."""

    seed: int = _c(ge=0)
    """Seed of the sample generator (commands and noise)."""
    n_samples: int = _c(gt=0)
    """Training samples per robot (paper 5.2: 200)."""
    command_limit_rad_s: float = _c(gt=0)
    """Wheel commands are drawn uniform in [-limit, limit]^2 (rad/s)."""
    hold_s: float = _c(gt=0)
    """Each command is held this long while the pose integrates the noiseless truth (s)."""
    test_grid_n: int = _c(ge=32)
    """Held-out noise-free test set: the centres of an n x n grid over the command square (n^2 >= 1000)."""


@dataclass(frozen=True)
class GPConfig:
    """Stage 02: batch-independent two-output GP per robot (paper eqs. 8-13)."""

    seed: int = _c(ge=0)
    """Seed for torch during fitting."""
    iterations: int = _c(gt=0)
    """Adam steps maximising the exact marginal log-likelihood."""
    learning_rate: float = _c(gt=0)
    """Adam learning rate."""
    ard: bool = _c()
    """One RBF length scale per input (u_l, u_r) when true, one shared when false."""
    noise_floor: float = _c(gt=0)
    """Lower bound of the (standardised) likelihood noise variance, for numerical safety."""


@dataclass(frozen=True)
class PathConfig:
    """A leader path. Which fields matter depends on ``kind`` (the others are ignored)."""

    kind: Literal["circle", "line", "figure_eight"] = _c()
    """circle: counter-clockwise, starting at the bottom (cx, cy - R) heading +x. line: from center_m
    along heading_rad at speed_m_s. figure_eight: x = cx + R sin(phi), y = cy + (R/2) sin(2 phi)."""
    center_m: tuple[float, float] = _c()
    """Circle / figure-eight centre, or the line's start point (m)."""
    radius_m: float = _c(ge=0)
    """Circle radius, figure-eight half width R (m)."""
    period_s: float = _c(gt=0)
    """Time for one lap of the circle or the figure-eight (s)."""
    heading_rad: float = _c()
    """Direction of the line (rad)."""
    speed_m_s: float = _c(ge=0)
    """Speed along the line (m/s)."""


@dataclass(frozen=True)
class ScenarioConfig:
    """Time base, leader path and test starts shared by every stage."""

    dt_s: float = _c(gt=0)
    """Physics step (s); metrics count physics steps k."""
    control_every: int = _c(gt=0)
    """Physics steps per control step (20 at dt 0.01 s: 5 Hz control)."""
    episode_steps: int = _c(gt=0)
    """Physics steps per episode (3000 = 30 s)."""
    settle_tol_m: float = _c(gt=0)
    """Settling tolerance: settled at the first k after which the position error stays below it."""
    path: str = _c()
    """Name of the leader path used by training and the paper scenarios (a key of ``paths``)."""
    paths: dict[str, PathConfig] = _c()
    """Available leader paths by name."""
    starts: dict[str, tuple[float, float, float]] = _c()
    """Stage-1 test starts (x m, y m, theta rad) by name: ``origin`` and ``untrained``."""

    @property
    def control_dt_s(self) -> float:
        """Duration of one control step (s)."""
        return self.dt_s * self.control_every

    @property
    def control_steps(self) -> int:
        """Control steps per episode."""
        return self.episode_steps // self.control_every


@dataclass(frozen=True)
class ObservationConfig:
    """Normalisation of the six TD3_1 inputs (robot-frame errors, their running sums and changes)."""

    error_scale_m: float = _c(gt=0)
    """e_x, e_y are divided by this (m)."""
    sum_scale_m: float = _c(gt=0)
    """The running sums of e_x, e_y over control steps are divided by this (m)."""
    delta_scale_m: float = _c(gt=0)
    """The one-control-step changes of e_x, e_y are divided by this (m)."""
    clip: float = _c(gt=0)
    """Normalised inputs are clipped to +- this."""


@dataclass(frozen=True)
class StartDistribution:
    """Random training start poses: uniform in a box, uniform heading, with a disc kept out."""

    x_range_m: tuple[float, float] = _c()
    """Range of start x (m)."""
    y_range_m: tuple[float, float] = _c()
    """Range of start y (m)."""
    exclude_center_m: tuple[float, float] = _c()
    """Centre of the disc no training episode starts in: the untrained test start (m)."""
    exclude_radius_m: float = _c(ge=0)
    """Radius of that disc (m)."""

    def __post_init__(self) -> None:
        for name in ("x_range_m", "y_range_m"):
            lo, hi = getattr(self, name)
            if not lo < hi:
                raise ValueError(f"{name}: expected [low, high] with low < high, got [{lo:g}, {hi:g}]")


@dataclass(frozen=True)
class RewardConfig:
    """Stage-1 dual-layer reward (paper eqs. 14-20) and our variants (see :mod:`gptd3.rewards`)."""

    variant: Literal["literal", "dense", "distance"] = _c()
    """literal: R1/R2 as read from the paper; dense: literal + -k_e e_d every step; distance: -k_e e_d."""
    p_threshold_m: float = _c(gt=0)
    """Error that switches R1 (far) to R2 (near) (m); paper 0.35."""
    k_d: float = _c(ge=0)
    """Coefficient of the distance-potential change in R1; paper 5."""
    r1: float = _c()
    """Action reward when the wheel-command norm reaches u_min; paper 0.2."""
    u_min_rad_s: float = _c(ge=0)
    """Minimum wheel-command norm for the action reward (rad/s); paper 10."""
    action_penalty: float = _c(le=0)
    """Action reward below u_min; paper -2."""
    k_p: float = _c(ge=0)
    """Coefficient of the moved-distance difference in R1; paper 5."""
    k_dx: float = _c(ge=0)
    """Coefficient of the |e_x| potential change in R2; paper 20."""
    k_dy: float = _c(ge=0)
    """Coefficient of the |e_y| potential change in R2; paper 20."""
    k_e: float = _c(ge=0)
    """Coefficient of the added dense term -k_e e_d (variants dense and distance), per metre and step."""


@dataclass(frozen=True)
class TD3Config:
    """stable-baselines3 TD3 (or DDPG) hyperparameters."""

    learning_rate: float = _c(gt=0)
    """Adam learning rate of actor and critics."""
    buffer_size: int = _c(gt=0)
    """Replay buffer capacity (transitions)."""
    batch_size: int = _c(gt=0)
    """Minibatch size."""
    gamma: float = _c(gt=0, le=1)
    """Discount factor per control step."""
    tau: float = _c(gt=0, le=1)
    """Polyak factor of the target networks."""
    learning_starts: int = _c(ge=0)
    """Transitions collected with random actions before learning."""
    action_noise_std: float = _c(ge=0)
    """Std of the Gaussian exploration noise, in normalised action units."""
    policy_delay: int = _c(gt=0)
    """Critic updates per actor update."""
    target_noise: float = _c(ge=0)
    """Target policy smoothing noise std."""
    target_noise_clip: float = _c(ge=0)
    """Target policy smoothing noise clip."""
    actor_hidden: tuple[int, ...] = _c(gt=0)
    """Hidden layer sizes of the actor (of each path, for the dual-path TD3_1 actor)."""
    critic_hidden: tuple[int, ...] = _c(gt=0)
    """Hidden layer sizes of each critic."""
    train_freq: int = _c(gt=0)
    """Environment steps between updates."""
    gradient_steps: int = _c(gt=0)
    """Gradient steps per update."""


@dataclass(frozen=True)
class Stage1Config:
    """Stage 03: TD3_1 single-robot tracking, trained in the GP virtual environment."""

    seeds: tuple[int, ...] = _c(ge=0)
    """One TD3_1 per seed."""
    total_steps: int = _c(gt=0)
    """Learning steps (control steps) per seed."""
    checkpoint_every: int = _c(gt=0)
    """Save a resumable checkpoint (model + replay buffer) every this many steps."""
    workers: int = _c(gt=0)
    """Parallel training processes (seeds), at most the number of cores used."""
    train_robots: tuple[str, ...] = _c()
    """GP models sampled per training episode (one robot each)."""
    eval_robot: str = _c()
    """The robot every stage-1 controller is evaluated on."""
    eval_plant_episodes: int = _c(gt=0)
    """Noise seeds per (controller, start) on the plant backend."""
    validation_episodes: int = _c(ge=0)
    """Model selection: at every checkpoint the policy runs this many fixed episodes from random training
    starts; the best-scoring policy is kept (0 = keep the last)."""
    action_range: float = _c(gt=0)
    """TD3_1 action range per channel (u_x, u_y), paper 40 (rad/s)."""
    observation: ObservationConfig = _c()
    """Input normalisation (shared by TD3_1 wherever it runs)."""
    train_starts: StartDistribution = _c()
    """Training start poses."""
    reward: RewardConfig = _c()
    """The stage-1 reward."""
    td3: TD3Config = _c()
    """Learner settings."""


@dataclass(frozen=True)
class FormationConfig:
    """The four-follower formation (paper 5.4) and the V slots of DESIGN section 2."""

    slots_m: dict[str, tuple[float, float]] = _c()
    """Follower name -> its slot in the leader frame (x forward, y left), m. The names are robots."""
    starts: dict[str, tuple[float, float, float]] = _c()
    """Follower name -> start pose (x m, y m, theta rad), paper 5.4."""
    neighbour_scale_m: float = _c(gt=0)
    """Neighbour positions in the follower's frame are divided by this in observations (m)."""


@dataclass(frozen=True)
class Stage2Config:
    """Stage 04: TD3_2 compensation shared by the followers, and the joint-training baselines."""

    seeds: tuple[int, ...] = _c(ge=0)
    """One TD3_2 per seed; TD3_2 seed s is trained on top of TD3_1 seed s (so these are stage-1 seeds)."""
    baseline_seeds: tuple[int, ...] = _c(ge=0)
    """Seeds of the DDPG and TD3 trained from scratch on the formation task."""
    total_steps: int = _c(gt=0)
    """Formation-environment control steps per training run (each gives one transition per follower)."""
    checkpoint_every: int = _c(gt=0)
    """Steps between resumable checkpoints (a multiple of the episode length)."""
    workers: int = _c(gt=0)
    """Parallel training processes."""
    action_range: float = _c(gt=0)
    """TD3_2 correction range per channel (paper 4.3: 2.5 rad/s), added to TD3_1's action."""
    k_d2: float = _c(ge=0)
    """Weight of the leader-centric error change in the reward (paper 5.4: 50)."""
    k_c: float = _c(ge=0)
    """Weight of the follower-centric (consensus) error change (paper 5.4: 1)."""
    train_start_jitter_m: float = _c(ge=0)
    """Training starts are the paper's, each moved uniformly by up to this in x and y (m)."""
    train_start_jitter_rad: float = _c(ge=0)
    """... and turned by up to this (rad). Evaluation uses the exact starts."""
    eval_plant_episodes: int = _c(gt=0)
    """Noise realisations per run on the plant backend (the same ones for every method: paired)."""
    consensus_gain: float = _c(ge=0)
    """Classical formation law: weight of the consensus correction on e_c (dimensionless)."""
    td3: TD3Config = _c()
    """Learner settings for TD3_2 and the from-scratch TD3/DDPG baselines. As in SB3, buffer_size and
    learning_starts count transitions (one per follower per step); train_freq counts formation steps."""


@dataclass(frozen=True)
class PIDConfig:
    """The paper's PID on robot-frame errors (paper 5.3); sums and changes per control step."""

    kp: tuple[float, float] = _c()
    """Proportional gains (x, y)."""
    ki: tuple[float, float] = _c()
    """Gains on the running sums (x, y)."""
    kd: tuple[float, float] = _c()
    """Gains on the one-step changes (x, y)."""


@dataclass(frozen=True)
class KanayamaConfig:
    """Kanayama et al. (1990) tracking law: v = v_r cos e_th + K_x e_x, w = w_r + v_r (K_y e_y + K_th sin e_th)."""

    k_x: float = _c(gt=0)
    """Forward gain (1/s)."""
    k_y: float = _c(gt=0)
    """Lateral gain (1/m^2)."""
    k_theta: float = _c(gt=0)
    """Heading gain (1/m)."""


@dataclass(frozen=True)
class BaselinesConfig:
    """Classical controllers, with the same observation-to-wheel path and limits as the policies."""

    pid: PIDConfig = _c()
    """Paper PID."""
    kanayama: KanayamaConfig = _c()
    """Kanayama tracking law."""


@dataclass(frozen=True)
class GridConfig:
    """Start poses for the generalisation test: an n x n grid of positions, each with every heading."""

    x_m: tuple[float, float] = _c()
    """Range of start x (m)."""
    y_m: tuple[float, float] = _c()
    """Range of start y (m)."""
    n: int = _c(ge=2)
    """Positions per axis."""
    headings_rad: tuple[float, ...] = _c()
    """Start headings tried at every position (rad)."""


@dataclass(frozen=True)
class RobustnessConfig:
    """Perturbations of the true plant for the robustness sweeps (stage 05)."""

    noise_fracs: tuple[float, ...] = _c(ge=0)
    """Speed-noise std levels, as fractions of the value (0.03 is the nominal 3 %)."""
    gain_scales: tuple[float, ...] = _c(gt=0, le=1)
    """Wheel-gain factors (0.7 = 30 % actuator gain loss)."""
    mismatch: dict[str, str] = _c()
    """Robot -> the robot whose actuator map it really has (its GP was fitted to its own)."""
    hardest_noise_frac: float = _c(ge=0)
    """Noise level of the hardest case (combined with the largest gain loss and the mismatch)."""
    hardest_gain_scale: float = _c(gt=0, le=1)
    """Gain factor of the hardest case."""


@dataclass(frozen=True)
class AblationConfig:
    """Seeds of the ablation trainings of stage 05 (each a subset of the stage-1 seeds)."""

    nominal_seeds: tuple[int, ...] = _c(ge=0)
    """TD3_1 trained in the nominal kinematic model (ideal actuators, no GP)."""
    literal_seeds: tuple[int, ...] = _c(ge=0)
    """TD3_1 trained with the literal reading of the dual-layer reward."""
    no_action_seeds: tuple[int, ...] = _c(ge=0)
    """TD3_2 without the TD3_1 action in its input (on TD3_1 of the same seed)."""


@dataclass(frozen=True)
class EvaluateConfig:
    """Stage 05: generalisation, robustness and ablations."""

    workers: int = _c(gt=0)
    """Parallel processes for ablation training and the start-grid evaluation."""
    paths: tuple[str, ...] = _c()
    """Leader paths of the generalisation test (keys of scenario.paths)."""
    grid: GridConfig = _c()
    """Start-pose grid."""
    robustness: RobustnessConfig = _c()
    """Plant perturbations."""
    ablations: AblationConfig = _c()
    """Ablation seeds."""


@dataclass(frozen=True)
class Config:
    """The whole of ``params.yaml`` for one profile."""

    robot: RobotConfig
    plant: PlantConfig
    data: DataConfig
    gp: GPConfig
    scenario: ScenarioConfig
    stage1: Stage1Config
    baselines: BaselinesConfig
    formation: FormationConfig
    stage2: Stage2Config
    evaluate: EvaluateConfig
    profile: str = "default"
    """Name of the profile these values were resolved for (not a key of params.yaml)."""
    source: str = "params.yaml"
    """File the values came from (not a key of params.yaml)."""

    @property
    def robot_names(self) -> tuple[str, ...]:
        """All robot names, in params.yaml order (leader first)."""
        return tuple(self.plant.robots)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data view (JSON-serialisable), e.g. to save beside a stage's outputs."""
        return _to_plain(dataclasses.asdict(self))


SECTIONS: tuple[str, ...] = tuple(f.name for f in dataclasses.fields(Config) if f.name not in ("profile", "source"))
"""Top-level sections of params.yaml, in order."""


# --------------------------------------------------------------------------------------------------
# Loading and validation
# --------------------------------------------------------------------------------------------------


def resolve_profile(profile: str) -> str:
    """``auto`` -> ``smoke`` when the ``CI`` environment variable is set, else ``default``."""
    if profile == "auto":
        return "smoke" if os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no") else "default"
    return profile


def load_config(path: str | os.PathLike = "params.yaml", profile: str = "default") -> Config:
    """Load, merge the profile overrides into, and validate ``params.yaml``.

    Args:
        path: The YAML file.
        profile: ``default``, a name under ``profiles:``, or ``auto`` (see :func:`resolve_profile`).

    Returns:
        The frozen :class:`Config`.

    Raises:
        ConfigError: one line naming the file, the key and what was expected.
    """
    path = Path(path)
    fname = path.name
    if not path.is_file():
        raise ConfigError(f"{path}: file not found (expected the pipeline's params.yaml)")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" near line {line + 1}" if line is not None else ""
        raise ConfigError(f"{fname}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{fname}: expected a mapping of sections at the top level")
    raw = copy.deepcopy(raw)
    profiles = raw.pop("profiles", {}) or {}
    if not isinstance(profiles, dict):
        raise ConfigError(f"{fname}: profiles: expected a mapping of profile name -> overrides")
    profile = resolve_profile(profile)
    if profile != "default":
        if profile not in profiles:
            known = ", ".join(["default", *profiles]) or "default"
            raise ConfigError(f"{fname}: profiles.{profile}: unknown profile (expected one of: {known})")
        raw = _merge(raw, profiles[profile], f"profiles.{profile}", fname)
    return parse_config(raw, fname, profile)


def parse_config(raw: dict[str, Any], fname: str = "params.yaml", profile: str = "default") -> Config:
    """Validate an already-merged mapping into a :class:`Config` (see :func:`load_config`)."""
    hints = typing.get_type_hints(Config)
    unknown = sorted(set(raw) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{fname}: {unknown[0]}: unknown section (expected one of: {', '.join(SECTIONS)}, profiles)")
    sections = {}
    for name in SECTIONS:
        if name not in raw:
            raise ConfigError(f"{fname}: {name}: missing section")
        sections[name] = _convert(raw[name], hints[name], name, fname)
    cfg = Config(**sections, profile=profile, source=fname)
    _cross_validate(cfg, fname)
    return cfg


def save_resolved(cfg: Config, path: str | os.PathLike) -> None:
    """Write the resolved configuration as JSON beside a stage's outputs (atomically)."""
    from gptd3.io import write_json

    write_json(path, cfg.to_dict())


def _merge(base: Any, over: Any, where: str, fname: str) -> Any:
    if isinstance(over, dict):
        if not isinstance(base, dict):
            raise ConfigError(f"{fname}: {where}: overrides a value that is not a mapping")
        out = dict(base)
        for k, v in over.items():
            if k not in base:
                raise ConfigError(f"{fname}: {where}.{k}: unknown key (a profile may only override existing keys)")
            out[k] = _merge(base[k], v, f"{where}.{k}", fname)
        return out
    return over


def _type_name(tp: Any) -> str:
    origin = typing.get_origin(tp)
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    if origin is Literal:
        return "one of " + ", ".join(map(str, typing.get_args(tp)))
    if origin is tuple:
        args = typing.get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_type_name(args[0])}s"
        return f"a list of {len(args)} numbers"
    if origin is dict:
        return "a mapping"
    if dataclasses.is_dataclass(tp):
        return "a mapping"
    return str(tp)


def _fail(fname: str, key: str, expected: str, value: Any) -> ConfigError:
    shown = json.dumps(value) if isinstance(value, (int, float, str, bool, type(None))) else type(value).__name__
    return ConfigError(f"{fname}: {key}: expected {expected}, got {shown}")


def _convert(value: Any, tp: Any, key: str, fname: str, bounds: dict | None = None) -> Any:
    """Convert ``value`` to type ``tp``, checking bounds, or raise a one-line ConfigError."""
    origin = typing.get_origin(tp)
    if dataclasses.is_dataclass(tp):
        if not isinstance(value, dict):
            raise _fail(fname, key, "a mapping", value)
        fields = {f.name: f for f in dataclasses.fields(tp) if f.init}
        unknown = sorted(set(value) - set(fields))
        if unknown:
            raise ConfigError(f"{fname}: {key}.{unknown[0]}: unknown key (expected one of: {', '.join(fields)})")
        hints = typing.get_type_hints(tp)
        kwargs = {}
        for name, f in fields.items():
            if name not in value:
                raise ConfigError(f"{fname}: {key}.{name}: missing key ({f.metadata.get('doc') or _doc_of(tp, name)})")
            b = {k: v for k, v in f.metadata.items() if k in ("gt", "ge", "lt", "le")}
            kwargs[name] = _convert(value[name], hints[name], f"{key}.{name}", fname, b)
        try:
            return tp(**kwargs)
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"{fname}: {key}: {exc}") from None
    if origin is dict:
        ktp, vtp = typing.get_args(tp)
        if not isinstance(value, dict) or not value:
            raise _fail(fname, key, "a non-empty mapping", value)
        return {str(k): _convert(v, vtp, f"{key}.{k}", fname, bounds) for k, v in value.items()}
    if origin is tuple:
        args = typing.get_args(tp)
        if not isinstance(value, (list, tuple)):
            raise _fail(fname, key, _type_name(tp), value)
        if len(args) == 2 and args[1] is Ellipsis:
            elem = [args[0]] * len(value)
            if not value:
                raise _fail(fname, key, f"a non-empty list of {_type_name(args[0])}s", value)
        else:
            elem = list(args)
            if len(value) != len(args):
                raise _fail(fname, key, _type_name(tp), value)
        pairs = enumerate(zip(value, elem, strict=True))
        return tuple(_convert(v, t, f"{key}[{i}]", fname, bounds) for i, (v, t) in pairs)
    if origin is Literal:
        choices = typing.get_args(tp)
        if value not in choices:
            raise _fail(fname, key, "one of " + ", ".join(map(str, choices)), value)
        return value
    if origin in (typing.Union, types.UnionType):
        args = [a for a in typing.get_args(tp) if a is not type(None)]
        if value is None:
            return None
        return _convert(value, args[0], key, fname, bounds)
    if tp is bool:
        if not isinstance(value, bool):
            raise _fail(fname, key, "true or false", value)
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(fname, key, _bounded("an integer", bounds), value)
        _check_bounds(value, bounds, key, fname, "an integer")
        return value
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise _fail(fname, key, _bounded("a number", bounds), value)
        value = float(value)
        if value != value or value in (float("inf"), float("-inf")):
            raise _fail(fname, key, "a finite number", value)
        _check_bounds(value, bounds, key, fname, "a number")
        return value
    if tp is str:
        if not isinstance(value, str) or not value:
            raise _fail(fname, key, "a non-empty string", value)
        return value
    raise TypeError(f"unsupported config type {tp!r} for {key}")  # a bug in this module, not in the YAML


def _bounded(what: str, bounds: dict | None) -> str:
    words = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    parts = [f"{words[k]} {v:g}" for k, v in (bounds or {}).items()]
    return what + (" " + " and ".join(parts) if parts else "")


def _check_bounds(value: float, bounds: dict | None, key: str, fname: str, what: str) -> None:
    b = bounds or {}
    ok = (
        ("gt" not in b or value > b["gt"])
        and ("ge" not in b or value >= b["ge"])
        and ("lt" not in b or value < b["lt"])
        and ("le" not in b or value <= b["le"])
    )
    if not ok:
        raise _fail(fname, key, _bounded(what, b), value)


def _doc_of(tp: type, name: str) -> str:
    return f"expected {_type_name(typing.get_type_hints(tp)[name])}"


def _to_plain(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _to_plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_to_plain(v) for v in obj]
    return obj


def _cross_validate(cfg: Config, fname: str) -> None:
    """Checks that span sections: names that must refer to robots, paths or starts."""
    names = cfg.robot_names
    if len(names) < 2:
        raise ConfigError(f"{fname}: plant.robots: expected a leader and at least one follower, got {len(names)}")
    if cfg.data.test_grid_n**2 < 1000:
        raise ConfigError(f"{fname}: data.test_grid_n: expected n with n^2 >= 1000, got {cfg.data.test_grid_n}")
    sc = cfg.scenario
    if sc.path not in sc.paths:
        raise ConfigError(f"{fname}: scenario.path: expected one of {', '.join(sc.paths)}, got {json.dumps(sc.path)}")
    if sc.episode_steps % sc.control_every:
        raise ConfigError(
            f"{fname}: scenario.episode_steps: expected a multiple of control_every ({sc.control_every}), "
            f"got {sc.episode_steps}"
        )
    for name in ("origin", "untrained"):
        if name not in sc.starts:
            raise ConfigError(f"{fname}: scenario.starts.{name}: missing key (the paper's two stage-1 test starts)")
    for name, p in sc.paths.items():
        if p.kind in ("circle", "figure_eight") and p.radius_m <= 0:
            raise ConfigError(f"{fname}: scenario.paths.{name}.radius_m: expected > 0 for a {p.kind}, got {p.radius_m}")
        if p.kind == "line" and p.speed_m_s <= 0:
            raise ConfigError(f"{fname}: scenario.paths.{name}.speed_m_s: expected > 0 for a line, got {p.speed_m_s}")
    s1 = cfg.stage1
    for i, name in enumerate(s1.train_robots):
        _check_name(cfg, name, f"stage1.train_robots[{i}]", fname)
    _check_name(cfg, s1.eval_robot, "stage1.eval_robot", fname)
    if len(set(s1.seeds)) != len(s1.seeds):
        raise ConfigError(f"{fname}: stage1.seeds: expected distinct seeds, got {list(s1.seeds)}")
    fm = cfg.formation
    for name in fm.slots_m:
        _check_name(cfg, name, f"formation.slots_m.{name}", fname)
    if set(fm.starts) != set(fm.slots_m):
        raise ConfigError(
            f"{fname}: formation.starts: expected the same followers as formation.slots_m "
            f"({', '.join(fm.slots_m)}), got {', '.join(fm.starts)}"
        )
    if len(fm.slots_m) < 2:
        raise ConfigError(f"{fname}: formation.slots_m: expected at least two followers, got {len(fm.slots_m)}")
    missing = sorted(set(cfg.stage2.seeds) - set(s1.seeds))
    if missing:
        raise ConfigError(
            f"{fname}: stage2.seeds: expected stage-1 seeds (TD3_2 seed s builds on TD3_1 seed s), "
            f"got {missing} not in stage1.seeds"
        )
    for sec in ("stage1", "stage2"):
        every, control = getattr(cfg, sec).checkpoint_every, sc.control_steps
        if every % control:
            raise ConfigError(
                f"{fname}: {sec}.checkpoint_every: expected a multiple of the episode length ({control} control "
                f"steps), got {every}"
            )
    ev = cfg.evaluate
    for i, p in enumerate(ev.paths):
        if p not in sc.paths:
            raise ConfigError(
                f"{fname}: evaluate.paths[{i}]: expected one of {', '.join(sc.paths)}, got {json.dumps(p)}"
            )
    for a, b in ev.robustness.mismatch.items():
        _check_name(cfg, a, f"evaluate.robustness.mismatch.{a}", fname)
        _check_name(cfg, b, f"evaluate.robustness.mismatch.{a}", fname)
    for need in (s1.eval_robot, *fm.slots_m):
        if need not in ev.robustness.mismatch:
            raise ConfigError(
                f"{fname}: evaluate.robustness.mismatch.{need}: missing key (every evaluated robot needs one)"
            )
    for key in ("nominal_seeds", "literal_seeds", "no_action_seeds"):
        extra = sorted(set(getattr(ev.ablations, key)) - set(s1.seeds))
        if extra:
            raise ConfigError(
                f"{fname}: evaluate.ablations.{key}: expected stage-1 seeds, got {extra} not in stage1.seeds"
            )
    for name, act in cfg.plant.robots.items():
        for d in act.dead_zone_rad_s:
            if d >= cfg.robot.wheel_limit_rad_s:
                raise ConfigError(
                    f"{fname}: plant.robots.{name}.dead_zone_rad_s: expected < wheel_limit_rad_s "
                    f"({cfg.robot.wheel_limit_rad_s:g}), got {d:g}"
                )


def _check_name(cfg: Config, name: str, key: str, fname: str) -> None:
    if name not in cfg.plant.robots:
        raise ConfigError(
            f"{fname}: {key}: expected {ROBOT_NAMES_HINT} ({', '.join(cfg.robot_names)}), got {json.dumps(name)}"
        )


def check_robot_name(cfg: Config, name: str, key: str) -> str:
    """Raise a ConfigError unless ``name`` is one of the plant's robots."""
    if name not in cfg.plant.robots:
        raise ConfigError(
            f"{cfg.source}: {key}: expected {ROBOT_NAMES_HINT} ({', '.join(cfg.robot_names)}), got {json.dumps(name)}"
        )
    return name
