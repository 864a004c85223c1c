"""Choosing the default TD3_1's training dynamics on validation scenarios, never on the test conditions.

The candidates are the training-dynamics variants (``mean``, ``posterior``, ``randomised``), each trained
on ``stage1.variant_seeds``. Every trained policy drives ``stage1.selection_episodes`` validation
scenarios drawn from the widest training distribution: a random training start (the untrained test start's
neighbourhood excluded), a random circle or line from ``stage1.randomisation`` (never the figure-eight),
one GP posterior function of a random training robot and randomised wheel gains and delay. Scenario i
uses seed 20000 + i for every candidate, so all of them meet the same scenarios.

A variant's score is the share of its episodes that settle (dwell definition), ties broken by the lower
median settling step; unsettled episodes count as never settling (K + 1).
"""

from __future__ import annotations

import numpy as np

from gptd3 import gp as gp_mod
from gptd3.config import TRAIN_DYNAMICS, Config
from gptd3.control import PolicyController
from gptd3.envs.dynamics import make_dynamics
from gptd3.envs.tracking import TrackingEnv
from gptd3.evaluation.metrics import median_or_none, settled_fraction, settling_step
from gptd3.evaluation.tracking import rollout
from gptd3.rl.train import TrainJob, load_model

SELECTION_SEED = 20_000


def validation_env(cfg: Config, predictor: gp_mod.FastGPPredictor) -> TrackingEnv:
    """The validation scenarios' environment (see the module docstring)."""
    robots = tuple(cfg.stage1.train_robots)
    dyn = make_dynamics("gp_randomised", cfg, robots, predictor)
    return TrackingEnv(cfg, dyn, robots, record=True, path_family=cfg.stage1.randomisation)


def validate_policy(cfg: Config, env: TrackingEnv, controller) -> list[int | None]:
    """Settling steps (dwell definition; None = never) of one controller on every validation scenario."""
    sc = cfg.scenario
    steps = []
    for i in range(cfg.stage1.selection_episodes):
        ep = rollout(env, controller, seed=SELECTION_SEED + i)
        steps.append(settling_step(ep.arrays["e_d"], sc.settle_tol_m, sc.settle_dwell_steps))
    return steps


def best_variant(table: dict[str, dict]) -> str:
    """The variant with the highest settled fraction, ties broken by the lower median settling step
    (unsettled = never); a remaining tie goes to the first in the table's order (the simpler variant)."""
    return max(
        table, key=lambda v: (table[v]["settled_fraction"], -table[v]["settling_step_median_unsettled_as_never"])
    )


def select_dynamics(cfg: Config, predictor: gp_mod.FastGPPredictor, jobs: dict[str, list[TrainJob]]) -> dict:
    """Score every candidate's trained seeds on the validation scenarios and pick the best.

    Args:
        jobs: ``{variant: [its trained jobs]}`` for the variants of :data:`~gptd3.config.TRAIN_DYNAMICS`.

    Returns:
        ``{"chosen", "rule", "episodes", "variants": {variant: {settled_fraction, settling_step_median,
        per_seed: {run: settled_fraction}}}}``; ``chosen`` is ``stage1.train_dynamics`` unless that is
        ``select``.
    """
    env = validation_env(cfg, predictor)
    never = cfg.scenario.episode_steps + 1
    table = {}
    for variant in TRAIN_DYNAMICS:
        all_steps, per_seed = [], {}
        for job in jobs[variant]:
            steps = validate_policy(cfg, env, PolicyController(load_model(job.model_path), job.name))
            per_seed[job.name] = settled_fraction(steps)
            all_steps += steps
        table[variant] = {
            "settled_fraction": settled_fraction(all_steps),
            "settling_step_median": median_or_none(all_steps),
            "settling_step_median_unsettled_as_never": float(np.median([never if s is None else s for s in all_steps])),
            "per_seed": per_seed,
        }
    best = best_variant(table)
    chosen = best if cfg.stage1.train_dynamics == "select" else cfg.stage1.train_dynamics
    return {
        "chosen": chosen,
        "best_on_validation": best,
        "mode": cfg.stage1.train_dynamics,
        "rule": "highest settled fraction on the validation scenarios, then the lower median settling step",
        "episodes": cfg.stage1.selection_episodes,
        "seeds": list(cfg.stage1.variant_seeds),
        "variants": table,
    }
