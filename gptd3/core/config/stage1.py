"""Section ``stage1``: TD3_1 training (observation, training starts, reward, the training-dynamics variants
and the validation set that chooses among them). Its TD3 settings are :class:`~gptd3.core.config.learner.TD3Config`.
"""

from __future__ import annotations

from typing import Literal

from pydantic import model_validator

from gptd3.core.config.base import (
    EvalOnly,
    Fixed,
    Int,
    Name,
    Names,
    Num,
    Pair,
    Section,
    Seeds,
    Workers,
    _check_ranges,
    _cross,
)
from gptd3.core.config.learner import TD3Config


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
