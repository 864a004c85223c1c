"""Sections ``evaluate``, ``adapt`` and ``state_gp`` (stages 05 to 07): the start grid, the changes of the
true plant, the ablation seeds, adaptation to a changed robot and the GP that sees the robot's state.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, model_validator

from gptd3.core.config.base import (
    Flag,
    Int,
    List,
    Name,
    Names,
    Num,
    Pair,
    Section,
    Seeds,
    Workers,
    _cross,
    _expect,
)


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
