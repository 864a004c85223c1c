"""The whole of ``params.yaml``: :class:`Config`, the checks across sections, and robot names.

The checks across sections that read the robots' hidden builds (``Config._physics``) and the robot table
(``plant.robots``) live in this module: ``tests/test_plant.py`` lets only modules named ``plant.py``,
``physics.py`` and ``config.py`` read them.
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from gptd3.core.config.base import Section, _cross, _keyed
from gptd3.core.config.baselines import BaselinesConfig
from gptd3.core.config.episode import ScenarioConfig
from gptd3.core.config.evaluation import AdaptConfig, EvaluateConfig, StateGPConfig
from gptd3.core.config.identification import DataConfig, GPConfig
from gptd3.core.config.learner import RLConfig
from gptd3.core.config.robots import PlantConfig, RobotConfig
from gptd3.core.config.stage1 import Stage1Config
from gptd3.core.config.stage2 import FormationConfig, Stage2Config

ROBOT_NAMES_HINT = "a robot listed under plant.robots"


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
