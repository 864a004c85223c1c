"""Typed, validated configuration loaded from ``params.yaml`` (pydantic v2 models).

``params.yaml`` is the single source of every number in the pipeline. It is read with ``yaml.safe_load``
into frozen pydantic models, one per section (no unknown keys; a field has no default unless leaving its key
out has a documented meaning, so a missing key fails). The checks are pydantic's own (strict types, bounds,
lengths, literals, model validators); :func:`_message` words the first error as a one-line
:class:`ConfigError` naming the file, the dotted key, what was expected and what was found, e.g.
``params.yaml: data.n_samples: expected an integer > 0, got -5``.

Profiles: ``params.yaml`` may hold ``profiles: {NAME: {section: {key: value}}}``. A profile is a nested
override of budgets only (sample counts, training steps, seeds, which named conditions run); it is merged
over the defaults before validation, so it cannot introduce unknown keys either. A profile key set to null
(``~``) drops that entry of the defaults: how a profile runs fewer of the named conditions of a mapping
such as ``evaluate.robustness.changes``. ``profile="auto"`` picks ``smoke`` when the ``CI``
environment variable is set and ``default`` otherwise.

Fields that decide what a training job produces are in its checkpoint fingerprint (see
:func:`training_settings`); the few that only select or evaluate jobs are marked with :func:`EvalOnly`.

``python -m gptd3.core.config [params.yaml]`` validates the file in every profile and prints the first
error as one line (the pipeline runs this before anything else).
"""

from __future__ import annotations

import copy
import json
import os
import sys
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, WrapValidator, model_validator
from pydantic_core import PydanticCustomError

from gptd3.core.io import write_json

ROBOT_NAMES_HINT = "a robot listed under plant.robots"


class ConfigError(ValueError):
    """A one-line, human-readable configuration error (file, key, expectation)."""


# --------------------------------------------------------------------------------------------------
# Types: pydantic constraints, each with the whole expectation for its error message
# --------------------------------------------------------------------------------------------------


def _expect(what: str, items: bool = False) -> WrapValidator:
    """Word any error of the value as ``expected WHAT`` (``items``: errors inside the value pass through)."""

    def wrap(value: Any, handler: Any) -> Any:
        try:
            return handler(value)
        except ValidationError as exc:
            errors = exc.errors()
            if items and all(e["loc"] and e["type"] != "missing" for e in errors):
                raise
            finite = any(e["type"] == "finite_number" for e in errors)
            raise PydanticCustomError(
                "expected", "expected {what}", {"what": "a finite number" if finite else what}
            ) from None

    return WrapValidator(wrap)


def _bounded(what: str, bounds: dict[str, float]) -> str:
    words = {"gt": ">", "ge": ">=", "lt": "<", "le": "<="}
    return " ".join([what, " and ".join(f"{words[k]} {v:g}" for k, v in bounds.items())]).strip()


def Num(**bounds: float) -> Any:  # noqa: N802 (a type, spelt like one)
    """A finite float (ints accepted, bools and strings not) within ``gt/ge/lt/le`` bounds."""
    return Annotated[float, Field(strict=True, allow_inf_nan=False, **bounds), _expect(_bounded("a number", bounds))]


def Int(**bounds: float) -> Any:  # noqa: N802
    """An int (bools and floats not accepted) within ``gt/ge/lt/le`` bounds."""
    return Annotated[int, Field(strict=True, **bounds), _expect(_bounded("an integer", bounds))]


def Fixed(item: Any, n: int = 2) -> Any:  # noqa: N802
    """A list of exactly ``n`` items (a tuple)."""
    return Annotated[tuple[(item,) * n], _expect(f"a list of {n} numbers", items=True)]


def List(item: Any, plural: str, min_length: int = 1) -> Any:  # noqa: N802
    """A list of any length >= ``min_length`` (a tuple)."""
    what = f"a {'non-empty ' if min_length else ''}list of {plural}"
    return Annotated[tuple[item, ...], Field(min_length=min_length), _expect(what, items=True)]


Flag = Annotated[bool, Field(strict=True), _expect("true or false")]
Name = Annotated[str, Field(strict=True, min_length=1), _expect("a non-empty string")]
Workers = Annotated[Literal["auto"] | Annotated[int, Field(strict=True, gt=0)], _expect('"auto" or a whole number > 0')]
"""Parallel processes: ``auto`` (every core this process may use, :func:`gptd3.core.numerics.usable_cores`) or a
number (capped by those cores). Results never depend on it."""
Pair = Fixed(Num())
Pose = Fixed(Num(), 3)
Seeds = List(Int(ge=0), "integers")
Names = List(Name, "names")


def EvalOnly(**kw: Any) -> Any:  # noqa: N802
    """A field that selects or evaluates training jobs but does not change what any one job produces."""
    return Field(json_schema_extra={"training": False}, **kw)


def _keyed(text: str, sep: str = ".") -> PydanticCustomError:
    """An error whose ``text`` starts with a key relative to the model that raises it; the formatter joins
    the model's location and the text with ``sep`` (``": "`` where the whole model is at fault)."""
    return PydanticCustomError("gptd3_keyed", "{text}", {"text": text, "sep": sep})


def _cross(key: str, expected: str, got: Any, sep: str = ".") -> PydanticCustomError:
    """A cross-field error: ``key: expected EXPECTED, got GOT``."""
    return _keyed(f"{key}: expected {expected}, got {_shown(got)}", sep)


def _shown(value: Any) -> str:
    if isinstance(value, (int, float, str, bool, type(None))):
        return json.dumps(value)
    if isinstance(value, (list, tuple)) and all(isinstance(v, (int, float, str)) for v in value):
        return json.dumps(list(value))
    return type(value).__name__


def _check_ranges(ranges: dict[str, tuple], expected: str, ok: Any) -> None:
    """Raise for the first ``name: (low, high)`` that ``ok(low, high)`` rejects (the model is at fault)."""
    for name, (lo, hi) in ranges.items():
        if not ok(lo, hi):
            raise _cross(name, expected, [lo, hi], sep=": ")


class Section(BaseModel):
    """Base of every section: frozen, no unknown keys, field docstrings as descriptions."""

    model_config = ConfigDict(frozen=True, extra="forbid", use_attribute_docstrings=True)

    @model_validator(mode="before")
    @classmethod
    def _keys(cls, data: Any) -> Any:
        """Unknown and missing keys, with the keys a section takes or the missing field's description."""
        if isinstance(data, dict):
            for key in data:
                if key not in cls.model_fields:
                    raise _keyed(f"{key}: unknown key (expected one of: {', '.join(cls.model_fields)})")
            for key, info in cls.model_fields.items():
                if info.is_required() and key not in data:
                    raise _keyed(f"{key}: missing key ({(info.description or 'required').splitlines()[0]})")
        return data


# --------------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------------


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
    physics: PhysicsConfig
    """Simulator settings (the mujoco backend)."""
    robots: dict[str, RobotBuildConfig] = Field(min_length=2)
    """Robot name -> its hidden physical build (leader first, then the followers)."""


class DataConfig(Section):
    """Stage 01: sensor-data synthesis."""

    seed: Int(ge=0)
    """Seed of the sample generator (commands and noise)."""
    n_samples: Int(gt=0)
    """Training samples per robot (paper 5.2: 200)."""
    command_limit_rad_s: Num(gt=0)
    """Wheel commands are drawn uniform in [-limit, limit]^2 (rad/s)."""
    hold_s: Num(gt=0)
    """Each command is held this long while the pose integrates the noiseless truth (s)."""
    test_grid_n: Int(ge=16)
    """Held-out noise-free test set: the centres of an n x n grid over the command square (n >= 16, so at
    least 256 points; the default's 40 gives 1600, the smoke profile's 16 only checks the code path)."""


class GPConfig(Section):
    """Stage 02: batch-independent two-output GP per robot (paper eqs. 8-13)."""

    seed: Int(ge=0)
    """Seed for torch during fitting."""
    iterations: Int(gt=0)
    """Adam steps maximising the exact marginal log-likelihood."""
    learning_rate: Num(gt=0)
    """Adam learning rate."""
    ard: Flag
    """One RBF length scale per input (u_l, u_r) when true, one shared when false."""
    noise_floor: Num(gt=0)
    """Lower bound of the (standardised) likelihood noise variance, for numerical safety."""
    figure_robot: Name
    """The robot whose GP surface is drawn in the paper's Fig. 6 analogue."""
    inputs: Literal["command", "command_and_twist"]
    """What the GP maps to (v, omega): ``command``, the wheel command (u_l, u_r) alone (the paper's), or
    ``command_and_twist``, the command and the twist measured on the hold before it (u_l, u_r, v_prev,
    omega_prev), for robots whose motors do not reach a command within one control period."""


class PathConfig(Section):
    """A leader path. Which fields matter depends on ``kind`` (the others are ignored)."""

    kind: Literal["circle", "line", "figure_eight", "sine"]
    """circle: counter-clockwise (or ``clockwise``), starting at the bottom (cx, cy - R) heading +x (-x).
    line: from center_m along heading_rad at speed_m_s. figure_eight: x = cx + R sin(phi),
    y = cy + (R/2) sin(2 phi). sine: the line, moved sideways by R sin(2 pi t / period) (a validation
    path only: no test drives it)."""
    center_m: Pair
    """Circle / figure-eight centre, or the start point of the line or sine (m)."""
    radius_m: Num(ge=0)
    """Circle radius, figure-eight half width R, sine amplitude (m)."""
    period_s: Num(gt=0)
    """Time for one lap of the circle or the figure-eight, or one wave of the sine (s)."""
    heading_rad: Num()
    """Direction of the line or sine (rad)."""
    speed_m_s: Num(ge=0)
    """Speed along the line, or the sine's speed along its axis (m/s)."""
    clockwise: Flag = False
    """Drive the circle clockwise (circles only)."""

    @model_validator(mode="after")
    def _shape(self) -> PathConfig:
        if self.kind in ("circle", "figure_eight", "sine") and self.radius_m <= 0:
            raise _cross("radius_m", f"> 0 for a {self.kind}", self.radius_m)
        if self.kind in ("line", "sine") and self.speed_m_s <= 0:
            raise _cross("speed_m_s", "> 0 for a line", self.speed_m_s)
        return self


class ScenarioConfig(Section):
    """Time base, leader path, test starts and the settling definition shared by every stage."""

    dt_s: Num(gt=0)
    """Physics step (s); metrics count physics steps k."""
    control_every: Int(gt=0)
    """Physics steps per control step (20 at dt 0.01 s: 5 Hz control)."""
    episode_steps: Int(gt=0)
    """Physics steps per episode (3000 = 30 s)."""
    settle_tol_m: Num(gt=0) = EvalOnly()
    """Settling tolerance (m): a run has settled at step k if its position error stays below this from k to
    the end of the episode ..."""
    settle_dwell_s: Num(ge=0) = EvalOnly()
    """... and that stretch lasts at least this long (s); otherwise it has not settled."""
    path: Name
    """Name of the leader path used by training and the paper scenarios (a key of ``paths``)."""
    paths: dict[str, PathConfig] = Field(min_length=1)
    """Available leader paths by name."""
    starts: dict[str, Pose] = EvalOnly()
    """Stage-1 test starts (x m, y m, theta rad) by name: ``origin`` and ``untrained``."""

    @property
    def control_dt_s(self) -> float:
        """Duration of one control step (s)."""
        return self.dt_s * self.control_every

    @property
    def control_steps(self) -> int:
        """Control steps per episode."""
        return self.episode_steps // self.control_every

    @property
    def settle_dwell_steps(self) -> int:
        """The dwell as a number of physics steps."""
        return round(self.settle_dwell_s / self.dt_s)

    @model_validator(mode="after")
    def _consistent(self) -> ScenarioConfig:
        if self.path not in self.paths:
            raise _cross("path", f"one of {', '.join(self.paths)}", self.path)
        if self.episode_steps % self.control_every:
            raise _cross("episode_steps", f"a multiple of control_every ({self.control_every})", self.episode_steps)
        for name in ("origin", "untrained"):
            if name not in self.starts:
                raise _keyed(f"starts.{name}: missing key (the paper's two stage-1 test starts)")
        if self.settle_dwell_steps >= self.episode_steps:
            raise _cross(
                "settle_dwell_s",
                f"shorter than the episode ({self.episode_steps * self.dt_s:g} s)",
                self.settle_dwell_s,
            )
        return self


class ObservationConfig(Section):
    """Normalisation of the six TD3_1 inputs (robot-frame errors, their running sums and changes)."""

    error_scale_m: Num(gt=0)
    """e_x, e_y are divided by this (m)."""
    sum_scale_m: Num(gt=0)
    """The running sums of e_x, e_y over control steps are divided by this (m)."""
    delta_scale_m: Num(gt=0)
    """The one-control-step changes of e_x, e_y are divided by this (m)."""
    clip: Num(gt=0)
    """Normalised inputs are clipped to +- this."""


class StartDistribution(Section):
    """Random training start poses: uniform in a box, uniform heading, with a disc kept out."""

    x_range_m: Pair
    """Range of start x (m)."""
    y_range_m: Pair
    """Range of start y (m)."""
    exclude_center_m: Pair
    """Centre of the disc no training episode starts in (m). Left out of params.yaml it is the untrained test
    start's (x, y), scenario.starts.untrained (see :meth:`Config._untrained_disc`)."""
    exclude_radius_m: Num(ge=0)
    """Radius of that disc (m)."""

    @model_validator(mode="after")
    def _ordered(self) -> StartDistribution:
        ranges = {"x_range_m": self.x_range_m, "y_range_m": self.y_range_m}
        _check_ranges(ranges, "[low, high] with low < high", lambda lo, hi: lo < hi)
        return self


class RewardConfig(Section):
    """Stage-1 dual-layer reward (paper eqs. 14-20) and our variants (see :mod:`gptd3.envs.rewards`)."""

    variant: Literal["literal", "dense", "distance"]
    """literal: R1/R2 as read from the paper; dense: literal + -k_e e_d every step; distance: -k_e e_d."""
    p_threshold_m: Num(gt=0)
    """Error that switches R1 (far) to R2 (near) (m); paper 0.35."""
    k_d: Num(ge=0)
    """Coefficient of the distance-potential change in R1; paper 5."""
    r1: Num()
    """Action reward when the wheel-command norm reaches u_min; paper 0.2."""
    u_min_rad_s: Num(ge=0)
    """Minimum wheel-command norm for the action reward (rad/s); paper 10."""
    action_penalty: Num(le=0)
    """Action reward below u_min; paper -2."""
    k_p: Num(ge=0)
    """Coefficient of the moved-distance difference in R1; paper 5."""
    k_dx: Num(ge=0)
    """Coefficient of the |e_x| potential change in R2; paper 20."""
    k_dy: Num(ge=0)
    """Coefficient of the |e_y| potential change in R2; paper 20."""
    k_e: Num(ge=0)
    """Coefficient of the added dense term -k_e e_d (variants dense and distance), per metre and step."""


class TD3Config(Section):
    """stable-baselines3 TD3 (or DDPG) hyperparameters."""

    learning_rate: Num(gt=0)
    """Adam learning rate of actor and critics."""
    buffer_size: Int(gt=0)
    """Replay buffer capacity (transitions)."""
    batch_size: Int(gt=0)
    """Minibatch size (at most buffer_size)."""
    gamma: Num(gt=0, le=1)
    """Discount factor per control step."""
    tau: Num(gt=0, le=1)
    """Polyak factor of the target networks."""
    learning_starts: Int(ge=0)
    """Transitions collected with random actions before learning."""
    action_noise_std: Num(ge=0)
    """Std of the Gaussian exploration noise, in normalised action units."""
    policy_delay: Int(gt=0)
    """Critic updates per actor update."""
    target_noise: Num(ge=0)
    """Target policy smoothing noise std."""
    target_noise_clip: Num(ge=0)
    """Target policy smoothing noise clip."""
    actor_hidden: List(Int(gt=0), "integers")
    """Hidden layer sizes of the actor (of each path, for the dual-path TD3_1 actor)."""
    critic_hidden: List(Int(gt=0), "integers")
    """Hidden layer sizes of each critic."""
    train_freq: Int(gt=0)
    """Environment steps between updates."""
    gradient_steps: Int(gt=0)
    """Gradient steps per update."""

    @model_validator(mode="after")
    def _batch_fits(self) -> TD3Config:
        if self.batch_size > self.buffer_size:
            raise _cross("batch_size", f"<= buffer_size ({self.buffer_size})", self.batch_size)
        return self


TRAIN_DYNAMICS = ("mean", "posterior", "randomised")
"""The TD3_1 training-dynamics variants (see :class:`RandomisationConfig` and docs/method.md)."""


class RandomisationConfig(Section):
    """What the ``randomised`` TD3_1 variant draws per training episode (on top of a GP posterior sample).

    Every range is ``[low, high]``, sampled uniformly. The figure-eight and the test starts stay out.
    """

    wheel_gain: Pair
    """Multiplier of each wheel command, drawn per wheel (an actuator that is weaker or stronger)."""
    delay_steps: Fixed(Int(ge=0))
    """Command delay in physics steps, an integer drawn from [low, high]: the previous command stays on
    for this long at the start of each control period."""
    line_fraction: Num(ge=0, le=1)
    """Share of episodes whose leader drives a straight line (the others drive a circle)."""
    circle_center_m: Fixed(Pair)
    """Circle centre: x range, y range (m)."""
    circle_radius_m: Pair
    """Circle radius range (m)."""
    circle_speed_m_s: Pair
    """Speed range along the circle (m/s; the lap time follows from the radius)."""
    clockwise_fraction: Num(ge=0, le=1)
    """Share of the circles driven clockwise. Tracking is symmetric under reflection, so a family that
    turns one way only is a defect (docs/method.md): params.yaml draws both ways equally (0.5). At 0 no draw
    is made (the episodes of a family without the option)."""
    line_start_m: Fixed(Pair)
    """Line start point: x range, y range (m)."""
    line_speed_m_s: Pair
    """Line speed range (m/s); the heading is uniform on the circle."""

    @model_validator(mode="after")
    def _ordered(self) -> RandomisationConfig:
        positive = {
            k: getattr(self, k) for k in ("wheel_gain", "circle_radius_m", "circle_speed_m_s", "line_speed_m_s")
        }
        boxes = {f"{k}[{i}]": getattr(self, k)[i] for k in ("circle_center_m", "line_start_m") for i in (0, 1)}
        ranges = {**positive, "delay_steps": self.delay_steps, **boxes}
        _check_ranges(ranges, "[low, high] with low <= high", lambda lo, hi: lo <= hi)
        _check_ranges(positive, "a positive range", lambda lo, hi: lo > 0)
        return self


class ValidationConfig(Section):
    """The blind validation set that chooses the default TD3_1 and the default residual TD3_1 among their
    training-dynamics variants (:mod:`gptd3.evaluation.validation`; the distribution: docs/method.md).

    Drawn once from ``seed``, independent of every test scenario: equal shares of counter-clockwise circles,
    clockwise circles, straight lines and sines (a path kind no test drives), each half from a start near
    the path's first point and half from one far from it, on a random training robot with one GP posterior
    function and the wheel gains and command delay of ``stage1.randomisation``. Circles and lines take
    their ranges from ``stage1.randomisation``."""

    seed: Int(ge=0)
    """Seed of the draw."""
    scenarios: Int(gt=0)
    """How many scenarios (a multiple of 8: four path kinds x near / far)."""
    near_m: Pair
    """Distance range of a near start from the path's first point (m); its heading is uniform."""
    far_m: Pair
    """Distance range of a far start (m)."""
    sine_amplitude_m: Pair
    """Range of the sine's sideways amplitude (m)."""
    sine_period_s: Pair
    """Range of the sine's wave period (s)."""
    bootstrap: Int(gt=0) = EvalOnly()
    """Bootstrap resamples of a score's 95 % interval (seeds and scenarios redrawn)."""

    @model_validator(mode="after")
    def _shape(self) -> ValidationConfig:
        if self.scenarios % 8:
            raise _cross("scenarios", "a multiple of 8 (four path kinds x near / far starts)", self.scenarios)
        ranges = {k: getattr(self, k) for k in ("near_m", "far_m", "sine_amplitude_m", "sine_period_s")}
        _check_ranges(ranges, "[low, high] with 0 < low <= high", lambda lo, hi: 0 < lo <= hi)
        return self


class Stage1Config(Section):
    """Stage 03: TD3_1 single-robot tracking, trained in the GP virtual environment."""

    seeds: Seeds = EvalOnly()
    """One TD3_1 per seed."""
    total_steps: Int(gt=0)
    """Learning steps (control steps) per seed."""
    checkpoint_every: Int(gt=0)
    """Save a resumable checkpoint (model + replay buffer) every this many steps (a multiple of the episode
    length; model selection runs at every checkpoint)."""
    workers: Workers = EvalOnly()
    """Parallel training processes (seeds): ``auto`` or a number, at most the cores this process may use."""
    train_robots: Names
    """GP models sampled per training episode (one robot each)."""
    eval_robot: Name = EvalOnly()
    """The robot every stage-1 controller is evaluated on."""
    eval_plant_episodes: Int(gt=0) = EvalOnly()
    """Noise seeds per (controller, start) on the plant backend."""
    validation_episodes: Int(ge=0)
    """Model selection: at every checkpoint the policy runs this many fixed episodes from random training
    starts; the best-scoring policy is kept (0 = keep the last)."""
    action_range: Num(gt=0)
    """TD3_1 action range per channel (u_x, u_y), paper 40 (rad/s); at most the wheel limit."""
    observation: ObservationConfig
    """Input normalisation (shared by TD3_1 wherever it runs)."""
    train_starts: StartDistribution
    """Training start poses."""
    reward: RewardConfig
    """The stage-1 reward."""
    td3: TD3Config
    """Learner settings."""
    train_dynamics: Literal["select", "mean", "posterior", "randomised"] = EvalOnly()
    """What the default TD3_1 (``td3_1``, which stage 2 builds on) and the default residual TD3_1 are
    trained in: ``mean`` the GP posterior mean (the paper), ``posterior`` one function drawn from each GP
    posterior per episode, ``randomised`` that plus ``randomisation``; ``select``: for each of the two
    families, the variant that scores best on the validation set (``validation``)."""
    variant_seeds: Seeds = EvalOnly()
    """Seeds on which every training-dynamics variant of TD3_1 and of the residual TD3_1 is trained (the
    ablation table; a subset of ``seeds``)."""
    validation: ValidationConfig = EvalOnly()
    """The validation set that ``train_dynamics: select`` chooses by."""
    randomisation: RandomisationConfig
    """Ranges of the ``randomised`` variant."""
    residual_bound: Num(gt=0, le=1)
    """The residual TD3_1 adds at most this share of the action range to Kanayama's action, per channel."""


class FormationConfig(Section):
    """The four-follower formation (paper 5.4) and its V slots behind the leader (see docs/method.md)."""

    slots_m: dict[str, Pair] = Field(min_length=2)
    """Follower name -> its slot in the leader frame (x forward, y left), m. The names are robots."""
    starts: dict[str, Pose]
    """Follower name -> start pose (x m, y m, theta rad), paper 5.4."""
    neighbour_scale_m: Num(gt=0)
    """Neighbour positions in the follower's frame are divided by this in observations (m)."""

    @model_validator(mode="after")
    def _same_followers(self) -> FormationConfig:
        if set(self.starts) != set(self.slots_m):
            raise _cross(
                "starts", f"the same followers as formation.slots_m ({', '.join(self.slots_m)})", ", ".join(self.starts)
            )
        return self


class Stage2Config(Section):
    """Stage 04: TD3_2 compensation shared by the followers, and the joint-training baselines."""

    seeds: Seeds = EvalOnly()
    """One TD3_2 per seed; TD3_2 seed s is trained on top of TD3_1 seed s (so these are stage-1 seeds)."""
    baseline_seeds: Seeds = EvalOnly()
    """Seeds of the DDPG and TD3 trained from scratch on the formation task."""
    total_steps: Int(gt=0)
    """Formation-environment control steps per training run (each gives one transition per follower)."""
    checkpoint_every: Int(gt=0)
    """Steps between resumable checkpoints (a multiple of the episode length)."""
    workers: Workers = EvalOnly()
    """Parallel training processes: ``auto`` or a number."""
    action_range: Num(gt=0)
    """TD3_2 correction range per channel (paper 4.3: 2.5 rad/s), added to TD3_1's action."""
    k_d2: Num(ge=0)
    """Weight of the leader-centric error change in the reward (paper 5.4: 50)."""
    k_c: Num(ge=0)
    """Weight of the follower-centric (consensus) error change (paper 5.4: 1)."""
    train_start_jitter_m: Num(ge=0)
    """Training starts are the paper's, each moved uniformly by up to this in x and y (m)."""
    train_start_jitter_rad: Num(ge=0)
    """... and turned by up to this (rad). Evaluation uses the exact starts."""
    eval_plant_episodes: Int(gt=0) = EvalOnly()
    """Noise realisations per run on the plant backend (the same ones for every method: paired)."""
    consensus_gain: Num(ge=0) = EvalOnly()
    """Classical formation law: weight of the consensus correction on e_c (dimensionless)."""
    td3: TD3Config
    """Learner settings for TD3_2 and the from-scratch TD3/DDPG baselines. As in SB3, buffer_size and
    learning_starts count transitions (one per follower per step); train_freq counts formation steps."""


class PIDConfig(Section):
    """The paper's PID on robot-frame errors (paper 5.3); sums and changes per control step."""

    kp: Pair
    """Proportional gains (x, y)."""
    ki: Pair
    """Gains on the running sums (x, y)."""
    kd: Pair
    """Gains on the one-step changes (x, y)."""


class KanayamaConfig(Section):
    """Kanayama et al. (1990) tracking law: v = v_r cos e_th + K_x e_x, w = w_r + v_r (K_y e_y + K_th sin e_th)."""

    k_x: Num(gt=0)
    """Forward gain (1/s)."""
    k_y: Num(gt=0)
    """Lateral gain (1/m^2)."""
    k_theta: Num(gt=0)
    """Heading gain (1/m)."""


class MPPIConfig(Section):
    """GP-MPPI (:mod:`gptd3.control.mppi`): sampling-based MPC on the GP of the robot it drives."""

    horizon_steps: Int(gt=0)
    """Planning horizon in control steps (0.2 s each)."""
    samples: Int(gt=0)
    """Action sequences sampled per decision."""
    temperature: Num(gt=0)
    """MPPI temperature lambda (cost units): lower = follow the best samples more greedily."""
    position_scale_m: Num(gt=0)
    """The running cost is (distance to the target / this)^2 per control step."""
    noise_std_rad_s: Num(gt=0)
    """Std of the sampling noise on each of u_x, u_y (rad/s)."""
    variance_weight: Num(ge=0)
    """Weight of the GP posterior variance of (v, omega) in the running cost (0 = off)."""
    seed: Int(ge=0)
    """Seed of the sampling noise (reset at every episode)."""


class BaselinesConfig(Section):
    """Classical controllers, with the same observation-to-wheel path and limits as the policies. One block
    per controller of the registry in :mod:`gptd3.agents.trackers` that is not learned."""

    pid: PIDConfig
    """Paper PID."""
    kanayama: KanayamaConfig
    """Kanayama tracking law."""
    mppi: MPPIConfig
    """GP-MPPI."""


class GridConfig(Section):
    """Start poses for the generalisation test: an n x n grid of positions, each with every heading."""

    x_m: Pair
    """Range of start x (m)."""
    y_m: Pair
    """Range of start y (m)."""
    n: Int(ge=2)
    """Positions per axis."""
    headings_rad: List(Num(), "numbers")
    """Start headings tried at every position (rad)."""
    plant_paths: List(Name, "names", min_length=0)
    """Leader paths whose grid is also driven on the true plant (``plant.backend``; keys of scenario.paths)."""
    plant_noise_runs: Int(gt=0)
    """Noise realisations per start on the true-plant grid."""


Factors = Annotated[tuple[Num(gt=0), Num(gt=0)], _expect("factors > 0")]
"""Two multipliers (left, right)."""


class PlantChange(Section):
    """A change of the true robots or floor, as multipliers of their hidden values (1.0 = unchanged)."""

    motor_strength: Factors = (1.0, 1.0)
    """Multiplies each motor's strength (left, right): 0.7 = 30 % weaker."""
    tyre_radius: Factors = (1.0, 1.0)
    """Multiplies each tyre's radius (0.95 = 5 % wear)."""
    payload_frac: Num(ge=0) = 0.0
    """Extra payload as a fraction of the robot's nominal mass (0.5 = +50 %)."""
    floor_friction: Num(gt=0) = 1.0
    """Multiplies the tyre-floor friction (0.5 = a slippery floor)."""
    speed_noise_frac: Num(ge=0) | None = None
    """Replaces plant.speed_noise_frac (None = unchanged)."""
    mismatch: Flag = False
    """Each robot really has the build of its evaluate.robustness.mismatch partner."""
    motors: Literal["unchanged", "torque_limited"] = "unchanged"
    """``torque_limited`` swaps in the slow motors of earlier runs (see plant.motors)."""


class RobustnessConfig(Section):
    """Changes of the true plant for the robustness sweeps (stage 05)."""

    noise_fracs: List(Num(ge=0), "numbers")
    """Speed-noise std levels, as fractions of the value (0.03 is the nominal 3 %)."""
    changes: dict[Name, PlantChange] = Field(min_length=1)
    """Named physical changes of the robots or the floor (label -> change)."""
    mismatch: dict[str, Name] = Field(min_length=1)
    """Robot -> the robot whose build it really has (its GP was fitted to its own)."""
    hardest: PlantChange
    """The hardest combination."""


class AblationConfig(Section):
    """Seeds of the ablations of the evaluate stage's table (each a subset of the stage-1 seeds); stage 03
    trains the TD3_1 ablations and stage 04 the TD3_2 one."""

    nominal_seeds: Seeds
    """TD3_1 trained in the nominal kinematic model (ideal actuators, no GP)."""
    literal_seeds: Seeds
    """TD3_1 trained with the literal reading of the dual-layer reward."""
    no_action_seeds: Seeds
    """TD3_2 without the TD3_1 action in its input (on TD3_1 of the same seed)."""


class AdaptConfig(Section):
    """Stage 06 ``adapt``: robots changed in service (on ``stage1.eval_robot``), new samples collected on
    them with the stage-01 protocol, the robot's GP refitted warm from its old hyperparameters, TD3_1
    fine-tuned in the refitted GP, all measured against the number of new samples."""

    workers: Workers
    """Parallel processes (one per changed robot and sample budget): ``auto`` or a number."""
    changes: dict[Name, PlantChange] = Field(min_length=1)
    """The changed robots (label -> change of the true robot)."""
    new_samples: List(Int(ge=0), "integers")
    """Budgets N of new samples (0 = no new data: the old GP and the un-adapted TD3_1)."""
    finetune_steps: List(Int(ge=0), "integers")
    """Budgets M of TD3_1 fine-tuning steps in the refitted GP (0 = the refitted GP alone, for MPPI)."""
    finetune_at: dict[Name, List(Int(gt=0), "integers", min_length=0)]
    """The changes and sample budgets N at which every TD3_1 seed is fine-tuned (change -> N budgets). The
    refit, MPPI, Kanayama and the un-adapted TD3_1 cover every change and N; fine-tuning, 6 seeds x 5000
    steps, is the one costly part, so the default profile fine-tunes where the question is asked."""
    eval_episodes: Int(gt=0)
    """Noise realisations per controller run, start and path on the true plant."""
    refit_iterations: Int(gt=0)
    """Adam iterations of a warm-started refit (from the old hyperparameters)."""
    keep_old: Int(ge=0)
    """The windowed refit keeps this many of the robot's most recent old samples beside the new ones."""
    test_grid_n: Int(gt=1)
    """Held-out accuracy on the changed robot: an n x n command grid, driven as stage 01's test set."""
    seed: Int(ge=0)
    """Seed of the new samples' commands and sensor noise."""
    paths: Names
    """Leader paths of the evaluation besides the test starts on ``scenario.path`` (keys of scenario.paths)."""

    @model_validator(mode="after")
    def _budgets(self) -> AdaptConfig:
        for key in ("new_samples", "finetune_steps"):
            v = list(getattr(self, key))
            if 0 not in v or v != sorted(set(v)):
                raise _cross(key, "increasing distinct budgets starting at 0", v)
        for label, ns in self.finetune_at.items():
            if label not in self.changes:
                raise _cross(f"finetune_at.{label}", f"one of adapt.changes ({', '.join(self.changes)})", label)
            if any(n not in self.new_samples for n in ns) or list(ns) != sorted(set(ns)):
                raise _cross(f"finetune_at.{label}", "increasing budgets > 0 of adapt.new_samples", list(ns))
        return self


class StateGPConfig(Section):
    """Stage 07 ``state_gp``: the GP of ``gp.inputs: command_and_twist`` against the paper's ``command`` GP,
    on the run's motors and on the other motor model, each robot's GPs fitted on the stage-01 protocol's
    samples of that motor model, and scored on its true plant."""

    workers: Workers
    """Parallel processes (TD3_1 training jobs, evaluations): ``auto`` or a number."""
    motors: tuple[Literal["webots", "torque_limited"], ...] = Field(min_length=1)
    """The motor models compared (plant.motors values)."""
    td3_motors: tuple[Literal["webots", "torque_limited"], ...]
    """The motor models (of ``motors``) on which TD3_1 is also trained in each GP; empty: MPPI only."""
    td3_seeds: Seeds = Field(min_length=1)
    """TD3_1 seeds trained in each GP of each of ``td3_motors``."""
    td3_dynamics: Literal["mean", "posterior", "randomised"]
    """The training dynamics of those TD3_1 (stage 03 chooses the default TD3_1's on the validation set; the
    report says whether the two agree)."""
    bootstrap: Int(gt=0)
    """Bootstrap resamples of the held-out points for the interval of a GP's one-step error."""

    @model_validator(mode="after")
    def _td3_motors(self) -> StateGPConfig:
        extra = [m for m in self.td3_motors if m not in self.motors]
        if extra:
            raise _cross("td3_motors", f"motor models of state_gp.motors ({', '.join(self.motors)})", extra[0])
        return self


class EvaluateConfig(Section):
    """Stage 05: generalisation, robustness and ablations."""

    workers: Workers
    """Parallel processes for the start-grid, validation and robustness evaluations: ``auto`` or a number."""
    paths: Names
    """Leader paths of the generalisation test (keys of scenario.paths)."""
    grid: GridConfig
    """Start-pose grid."""
    robustness: RobustnessConfig
    """Plant perturbations."""
    ablations: AblationConfig
    """Ablation seeds."""


class RLConfig(Section):
    """The implementation of TD3 and DDPG that trains every learned controller (stages 03, 04 and adapt)."""

    backend: Literal["fused", "sb3"]
    """``fused``: stable-baselines3's algorithm with a fused update (:mod:`gptd3.rl.fused`; ``make bench``
    measures its speed against SB3's); ``sb3``: stable-baselines3's own classes. Models of both load alike."""


class Config(Section):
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
    adapt: AdaptConfig
    state_gp: StateGPConfig
    rl: RLConfig
    runner: Literal["local", "ray"]
    """Where training jobs run: ``local`` worker processes or ``ray`` tasks (docs/sweeps.md); ``$GPTD3_RUNNER``
    overrides it and ``$RAY_ADDRESS`` selects ``ray``. It never changes what a job produces."""
    profile: str = Field(default="default", exclude=True)
    """Name of the profile these values were resolved for (not a key of params.yaml)."""
    source: str = Field(default="params.yaml", exclude=True)
    """File the values came from (not a key of params.yaml)."""

    @model_validator(mode="before")
    @classmethod
    def _untrained_disc(cls, data: Any) -> Any:
        """Fill in ``stage1.train_starts.exclude_center_m`` where params.yaml leaves it out."""
        try:
            starts, untrained = data["stage1"]["train_starts"], data["scenario"]["starts"]["untrained"]
        except (KeyError, TypeError):
            return data
        if isinstance(starts, dict) and "exclude_center_m" not in starts and isinstance(untrained, (list, tuple)):
            starts = {**starts, "exclude_center_m": list(untrained[:2])}
            data = {**data, "stage1": {**data["stage1"], "train_starts": starts}}
        return data

    @property
    def robot_names(self) -> tuple[str, ...]:
        """All robot names, in params.yaml order (leader first)."""
        return tuple(self.plant.robots)

    def to_dict(self) -> dict[str, Any]:
        """Plain-data view (JSON-serialisable), e.g. to save beside a stage's outputs."""
        return self.model_dump(mode="json")

    @model_validator(mode="after")
    def _names(self) -> Config:
        """Names that must refer to robots, paths or mismatch partners."""
        robots = f"{ROBOT_NAMES_HINT} ({', '.join(self.robot_names)})"
        s1, ev, sc = self.stage1, self.evaluate, self.scenario
        refs = [(f"stage1.train_robots[{i}]", n) for i, n in enumerate(s1.train_robots)]
        refs += [("stage1.eval_robot", s1.eval_robot), *((f"formation.slots_m.{n}", n) for n in self.formation.slots_m)]
        for a, b in ev.robustness.mismatch.items():
            refs += [(f"evaluate.robustness.mismatch.{a}", a), (f"evaluate.robustness.mismatch.{a}", b)]
        for key, name in [*refs, ("gp.figure_robot", self.gp.figure_robot)]:
            if name not in self.plant.robots:
                raise _cross(key, robots, name)
        for key, paths in (("paths", ev.paths), ("grid.plant_paths", ev.grid.plant_paths)):
            for i, p in enumerate(paths):
                if p not in sc.paths:
                    raise _cross(f"evaluate.{key}[{i}]", f"one of {', '.join(sc.paths)}", p)
        for need in (s1.eval_robot, *self.formation.slots_m):
            if need not in ev.robustness.mismatch:
                raise _keyed(f"evaluate.robustness.mismatch.{need}: missing key (every evaluated robot needs one)")
        return self

    @model_validator(mode="after")
    def _seeds_and_budgets(self) -> Config:
        """Seed sets built on the stage-1 seeds, checkpoints at episode ends, the action range in the wheel limit."""
        s1, ab = self.stage1, self.evaluate.ablations
        if len(set(s1.seeds)) != len(s1.seeds):
            raise _cross("stage1.seeds", "distinct seeds", list(s1.seeds))
        subsets = {
            "stage2.seeds": ("stage-1 seeds (TD3_2 seed s builds on TD3_1 seed s)", self.stage2.seeds),
            "stage1.variant_seeds": ("stage-1 seeds", s1.variant_seeds),
            **{f"evaluate.ablations.{k}": ("stage-1 seeds", getattr(ab, k)) for k in type(ab).model_fields},
        }
        for key, (expected, seeds) in subsets.items():
            if extra := sorted(set(seeds) - set(s1.seeds)):
                raise _cross(key, expected, extra)
        steps = self.scenario.control_steps
        for key, every in (("stage1", s1.checkpoint_every), ("stage2", self.stage2.checkpoint_every)):
            if every % steps:
                raise _cross(
                    f"{key}.checkpoint_every", f"a multiple of the episode length ({steps} control steps)", every
                )
        if s1.action_range > (limit := self.robot.wheel_limit_rad_s):
            raise _cross("stage1.action_range", f"<= robot.wheel_limit_rad_s ({limit:g})", s1.action_range)
        return self

    @model_validator(mode="after")
    def _physics(self) -> Config:
        """Every robot's wheels can turn and hold full speed; the MuJoCo step divides the physics step."""
        ph, limit, dt = self.plant.physics, self.robot.wheel_limit_rad_s, self.scenario.dt_s
        for name, b in self.plant.robots.items():
            for f, strength in zip(b.wheel_friction_nm, b.motor_strength, strict=True):
                if f >= (stop := ph.motor_kv_nm_s * strength * limit):
                    expected = f"< kv x strength x wheel limit ({stop:g} N m; more would stop the wheel)"
                    raise _cross(f"plant.robots.{name}.wheel_friction_nm", expected, f)
            for f, tau in zip(b.wheel_friction_nm, b.torque_limit_nm, strict=True):
                if tau <= (hold := ph.back_emf_nm_s * limit + f):
                    expected = f"> what holding full speed needs (back-EMF x wheel limit + friction = {hold:g} N m)"
                    raise _cross(f"plant.robots.{name}.torque_limit_nm", expected, tau)
        substeps = dt / ph.timestep_s
        if abs(substeps - round(substeps)) > 1e-9 or round(substeps) < 1:
            raise _cross("plant.physics.timestep_s", f"a divisor of scenario.dt_s ({dt:g} s)", ph.timestep_s)
        return self


SECTIONS: tuple[str, ...] = tuple(n for n in Config.model_fields if n not in ("profile", "source"))
"""Top-level sections of params.yaml, in order."""


# --------------------------------------------------------------------------------------------------
# Loading, profiles and errors
# --------------------------------------------------------------------------------------------------


def resolve_profile(profile: str) -> str:
    """``auto`` -> ``smoke`` when the ``CI`` environment variable is set, else ``default``."""
    if profile == "auto":
        return "smoke" if os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no") else "default"
    return profile


def read_params(path: str | os.PathLike) -> dict[str, Any]:
    """The raw mapping of a params file (profiles included), with one-line errors for a missing or bad file."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: file not found (expected the pipeline's params.yaml)")
    try:
        raw = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        line = getattr(getattr(exc, "problem_mark", None), "line", None)
        where = f" near line {line + 1}" if line is not None else ""
        raise ConfigError(f"{path.name}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"{path.name}: expected a mapping of sections at the top level")
    return raw


def profiles_of(path: str | os.PathLike) -> list[str]:
    """``default`` and every profile a params file defines."""
    profiles = read_params(path).get("profiles") or {}
    return ["default", *profiles] if isinstance(profiles, dict) else ["default"]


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
    fname = Path(path).name
    raw = copy.deepcopy(read_params(path))
    profiles = raw.pop("profiles", {}) or {}
    if not isinstance(profiles, dict):
        raise ConfigError(f"{fname}: profiles: expected a mapping of profile name -> overrides")
    profile = resolve_profile(profile)
    if profile != "default":
        if profile not in profiles:
            raise ConfigError(
                f"{fname}: profiles.{profile}: unknown profile (expected one of: {', '.join(['default', *profiles])})"
            )
        raw = _merge(raw, profiles[profile], f"profiles.{profile}", fname)
    return parse_config(raw, fname, profile)


def parse_config(raw: dict[str, Any], fname: str = "params.yaml", profile: str = "default") -> Config:
    """Validate an already-merged mapping into a :class:`Config` (see :func:`load_config`)."""
    unknown = sorted(set(raw) - set(SECTIONS))
    if unknown:
        raise ConfigError(f"{fname}: {unknown[0]}: unknown section (expected one of: {', '.join(SECTIONS)}, profiles)")
    missing = [s for s in SECTIONS if s not in raw]
    if missing:
        raise ConfigError(f"{fname}: {missing[0]}: missing section")
    try:
        return Config.model_validate({**raw, "profile": profile, "source": fname})
    except ValidationError as exc:
        raise ConfigError(f"{fname}: {_message(exc.errors()[0])}") from None


def with_overrides(cfg: Config, overrides: dict[str, Any]) -> Config:
    """A copy of ``cfg`` with dotted keys replaced (``{"stage1.reward.k_e": 4.0}``), validated again."""
    raw = cfg.to_dict()
    for dotted, value in overrides.items():
        node = raw
        *parents, last = dotted.split(".")
        for part in parents:
            if not isinstance(node, dict) or part not in node:
                raise ConfigError(f"{cfg.source}: {dotted}: unknown key")
            node = node[part]
        if not isinstance(node, dict) or last not in node:
            raise ConfigError(f"{cfg.source}: {dotted}: unknown key")
        node[last] = value
    return parse_config(raw, cfg.source, cfg.profile)


def training_settings(cfg: Config, sections: tuple[str, ...]) -> dict[str, Any]:
    """The values of ``sections`` that decide what a training job produces: everything but the
    :func:`EvalOnly` fields, as plain data (part of the job's checkpoint fingerprint)."""
    return {name: _strip_eval_only(getattr(cfg, name)) for name in sections}


def _strip_eval_only(model: BaseModel) -> dict[str, Any]:
    out = {}
    for name, info in type(model).model_fields.items():
        if (info.json_schema_extra or {}).get("training") is False:
            continue
        value = getattr(model, name)
        if isinstance(value, BaseModel):
            out[name] = _strip_eval_only(value)
        elif isinstance(value, dict):
            out[name] = {k: _strip_eval_only(v) if isinstance(v, BaseModel) else v for k, v in value.items()}
        else:
            out[name] = value
    return json.loads(json.dumps(out))


def save_resolved(cfg: Config, path: str | os.PathLike) -> None:
    """Write the resolved configuration as JSON beside a stage's outputs (atomically)."""
    write_json(path, {"profile": cfg.profile, **cfg.to_dict()})


def _merge(base: Any, over: Any, where: str, fname: str) -> Any:
    if isinstance(over, dict):
        if not isinstance(base, dict):
            raise ConfigError(f"{fname}: {where}: overrides a value that is not a mapping")
        out = dict(base)
        for k, v in over.items():
            if k not in base:
                raise ConfigError(f"{fname}: {where}.{k}: unknown key (a profile may only override existing keys)")
            if v is None:
                del out[k]  # dropped (a required key then fails validation as missing)
            else:
                out[k] = _merge(base[k], v, f"{where}.{k}", fname)
        return out
    return over


def _message(err: dict) -> str:
    """One pydantic error as ``key: expected ..., got ...``."""
    key = "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in err["loc"]).lstrip(".")
    kind, ctx = err["type"], err.get("ctx") or {}
    if kind == "gptd3_keyed":
        return f"{key}{ctx['sep']}{err['msg']}" if key else err["msg"]
    if kind == "expected":
        what = ctx["what"]
    elif kind == "literal_error":
        what = "one of " + ctx["expected"].replace("'", "").replace(" or ", ", ")
    elif kind in ("model_type", "dict_type", "model_attributes_type"):
        what = "a mapping"
    elif kind == "too_short":
        what = "a non-empty mapping" if ctx["min_length"] == 1 else f"a mapping of {ctx['min_length']} or more entries"
    else:
        return f"{key}: {err['msg']}, got {_shown(err['input'])}"
    return f"{key}: expected {what}, got {_shown(err['input'])}"


def check_robot_name(cfg: Config, name: str, key: str) -> str:
    """Raise a ConfigError unless ``name`` is one of the plant's robots."""
    if name not in cfg.plant.robots:
        raise ConfigError(
            f"{cfg.source}: {key}: expected {ROBOT_NAMES_HINT} ({', '.join(cfg.robot_names)}), got {json.dumps(name)}"
        )
    return name


def main(argv: list[str] | None = None) -> int:
    """Validate a params file in every profile; print the first error as one line."""
    path = (argv if argv is not None else sys.argv[1:] or ["params.yaml"])[0]
    try:
        for profile in profiles_of(path):
            load_config(path, profile)
    except ConfigError as exc:
        print(f"ConfigError: {exc}", file=sys.stderr)
        return 2
    print(f"{path}: valid ({', '.join(profiles_of(path))})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
