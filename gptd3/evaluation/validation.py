"""The blind validation set: scenarios drawn once, before any result, that choose the default TD3_1 and
the default residual TD3_1 among their training-dynamics variants, and never a test scenario.

The distribution (``stage1.validation``, docs/method.md "Choosing the training dynamics") covers what
the learned controllers may meet, in equal shares: circles turning left, circles turning right, straight
lines and sines (a path kind that no test drives), each half from a start *near* the path's first point
and half from one *far* from it. Circles and lines take the ranges of ``stage1.randomisation``; every
scenario runs on a random training robot, in one function drawn from its GP posterior, with a random
gain per wheel and a command delay from the same ranges. The draw reads nothing of the test scenarios
(``scenario.starts``, ``scenario.paths``, the evaluate stage's grid), so no test number can enter the
choice (tests/test_validation.py).

Each scenario carries its feasibility (:func:`~gptd3.evaluation.reachability.feasibility`, for the
robot's top speed in that scenario's GP function and wheel gains); a score is the settled share over the
feasible scenarios, with a bootstrap 95 % interval that redraws both the trained seeds and the scenarios, and
beside it the speed score's IQM over scenarios x runs with rliable's stratified interval
(:mod:`gptd3.evaluation.scores`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass

import numpy as np

from gptd3.agents import parts
from gptd3.core.config import Config, PathConfig
from gptd3.envs.dynamics import ScenarioGPDynamics
from gptd3.envs.tracking import TrackingEnv
from gptd3.evaluation import scores
from gptd3.evaluation.metrics import settled_ci_two_way, settling_step
from gptd3.evaluation.reachability import feasibility, held_twist, top_speed
from gptd3.evaluation.tracking_rollouts import rollout_batch
from gptd3.models.predictor import FastGPPredictor, PosteriorSample
from gptd3.robot.scenario import path_positions, path_trajectory, random_circle, random_line

KINDS = ("circle_left", "circle_right", "line", "sine")
"""The path kinds of the set, in equal shares."""
START_KINDS = ("near", "far")
SPEED_GRID = 41
"""Points per action channel of the grid that finds a scenario's top speed (2 rad/s apart at +-40; the
straight-ahead command is on it)."""
EPISODE_SEED = 20_000
"""Scenario i runs its episode with seed ``EPISODE_SEED + i`` (the GP backend draws nothing from it)."""


@dataclass(frozen=True)
class ValidationScenario:
    """One validation scenario: a leader path, a start, a robot and its actuators, a GP function."""

    index: int
    kind: str
    start_kind: str
    path: PathConfig
    start: tuple[float, float, float]
    robot: str
    wheel_gain: tuple[float, float]
    delay_steps: int
    sample_seed: int

    def describe(self) -> dict:
        """The scenario as JSON (``stage1.json``'s ``validation_set``)."""
        return asdict(self) | {"path": self.path.model_dump(mode="json")}


def _path(kind: str, cfg: Config, rng: np.random.Generator) -> PathConfig:
    rz, v = cfg.stage1.randomisation, cfg.stage1.validation
    if kind.startswith("circle"):
        return random_circle(rz, rng, clockwise=kind == "circle_right")
    line = random_line(rz, rng)
    if kind == "line":
        return line
    amplitude, period = rng.uniform(*v.sine_amplitude_m), rng.uniform(*v.sine_period_s)
    return line.model_copy(update={"kind": "sine", "radius_m": amplitude, "period_s": period})


def draw_scenarios(cfg: Config) -> list[ValidationScenario]:
    """The validation set of ``stage1.validation`` (module docstring): the same for a given seed and
    distribution, whatever the test scenarios are."""
    v, rz = cfg.stage1.validation, cfg.stage1.randomisation
    robots = tuple(cfg.stage1.train_robots)
    rng = np.random.default_rng(v.seed)
    cells = [(k, s) for k in KINDS for s in START_KINDS]
    out = []
    for i in range(v.scenarios):
        kind, start_kind = cells[i % len(cells)]
        path = _path(kind, cfg, rng)
        p0 = path_positions(path, np.zeros(1))[0]
        dist = rng.uniform(*(v.near_m if start_kind == "near" else v.far_m))
        bearing = rng.uniform(-np.pi, np.pi)
        start = (
            float(p0[0] + dist * np.cos(bearing)),
            float(p0[1] + dist * np.sin(bearing)),
            float(rng.uniform(-np.pi, np.pi)),
        )
        out.append(
            ValidationScenario(
                index=i,
                kind=kind,
                start_kind=start_kind,
                path=path,
                start=start,
                robot=robots[int(rng.integers(len(robots)))],
                wheel_gain=tuple(float(g) for g in rng.uniform(*rz.wheel_gain, size=2)),
                delay_steps=int(rng.integers(rz.delay_steps[0], rz.delay_steps[1] + 1)),
                sample_seed=int(rng.integers(2**31)),
            )
        )
    return out


def scenario_twist(sample: PosteriorSample, idx: np.ndarray, gain: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The twist a scenario's GP function gives commands ``u`` ``(N, 2)`` held (the gains act on the command;
    a state-aware GP's held fixed point, :func:`~gptd3.evaluation.reachability.held_twist`)."""
    twist_input = sample.predictor.n_inputs > 2
    return held_twist(lambda q: sample.mean(q, np.repeat(idx, len(q))), u * gain, twist_input)


class ValidationSet:
    """The scenarios of :func:`draw_scenarios` with their GP functions, feasibility and environments.

    Args:
        cfg: Configuration.
        predictor: The fitted GPs (every training robot).
    """

    def __init__(self, cfg: Config, predictor: FastGPPredictor) -> None:
        self.cfg = cfg
        self.scenarios = draw_scenarios(cfg)
        self.dynamics, self.feasibility = [], []
        for s in self.scenarios:
            sample = PosteriorSample(predictor, np.random.default_rng(s.sample_seed))
            dyn = ScenarioGPDynamics(predictor, [s.robot], sample, [s.wheel_gain], s.delay_steps)
            idx = predictor.index([s.robot])
            gain = np.asarray(s.wheel_gain)
            v_max = top_speed(cfg, lambda u, smp=sample, g=gain, i=idx: scenario_twist(smp, i, g, u), n=SPEED_GRID)
            target = path_trajectory(cfg.scenario, s.path)
            self.dynamics.append(dyn)
            self.feasibility.append(feasibility(cfg.scenario, target, s.start, v_max))
        self.feasible = [i for i, f in enumerate(self.feasibility) if f["feasible"]]

    def envs(self) -> list[TrackingEnv]:
        """One recording environment per scenario (fresh, so a batch can run in lockstep)."""
        return [
            parts.tracking_env(self.cfg, dyn, [s.robot], leader_path=s.path, start=s.start, record=True)
            for s, dyn in zip(self.scenarios, self.dynamics, strict=True)
        ]

    def settling_steps(self, controller) -> list[int | None]:
        """Settling steps (dwell definition; None = never) of ``controller`` on every scenario, one batch."""
        sc = self.cfg.scenario
        episodes = rollout_batch(self.envs(), controller, [EPISODE_SEED + s.index for s in self.scenarios])
        return [settling_step(ep.arrays["e_d"], sc.settle_tol_m, sc.settle_dwell_steps) for ep in episodes]

    def describe(self) -> dict:
        """``stage1.json``'s ``validation_set``: every scenario with its feasibility, and the infeasible ones."""
        return {
            "seed": self.cfg.stage1.validation.seed,
            "n_scenarios": len(self.scenarios),
            "n_feasible": len(self.feasible),
            "infeasible": [i for i in range(len(self.scenarios)) if i not in self.feasible],
            "scenarios": [s.describe() | f for s, f in zip(self.scenarios, self.feasibility, strict=True)],
        }

    def score(self, per_run: dict[str, Sequence[int | None]]) -> dict:
        """The score of a family or variant from its runs' settling steps on every scenario.

        Returns:
            :func:`gptd3.evaluation.scores.summarise` of its runs on the feasible scenarios, with ``ci95`` (the
            settled share's, redrawing runs and scenarios: :func:`settled_ci_two_way`), ``speed_iqm_ci95``
            (rliable's stratified bootstrap: :func:`gptd3.evaluation.scores.iqm_ci`) and ``per_kind: {kind:
            settled share}``.
        """
        feas = self.feasible
        bounds = [self.feasibility[i]["reach_bound_steps"] for i in feas]
        steps = {n: [run[i] for i in feas] for n, run in per_run.items()}
        out = scores.summarise(steps, bounds, self.cfg.scenario.episode_steps)
        table = scores.tables(list(steps.values()), bounds)
        kinds = {k: [j for j, i in enumerate(feas) if self.scenarios[i].kind == k] for k in KINDS}
        v = self.cfg.stage1.validation
        empty = [float("nan"), float("nan")]
        return {
            **out,
            "ci95": settled_ci_two_way(table["settled"], v.bootstrap, seed=v.seed),
            "speed_iqm_ci95": scores.iqm_ci(table["speed"], seed=v.seed) if table["speed"].size else empty,
            "per_kind": {k: float(table["settled"][:, cols].mean()) for k, cols in kinds.items() if cols},
        }
