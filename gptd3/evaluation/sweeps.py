"""Scoring a sweep's settings (``make sweep``, :mod:`gptd3.sweep`): each trained policy from both test starts on
the GP backend, as stage 03 scores them, on the validation scenarios stage 03 selects on (the settled share
with the two-way interval stage 03 reports, and rliable's IQM of the speed score), on the start grid of every
``evaluate.grid.plant_paths`` path on the GP backend (over its feasible starts, as the evaluate stage counts
them), and, with ``--plant``, on the true plant.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from gptd3.agents.trackers import PolicyController, ResidualController
from gptd3.core.config import Config
from gptd3.core.paths import Paths
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.ablations import AblationController, ablation
from gptd3.evaluation.generalisation import grid_feasibility, grid_starts
from gptd3.evaluation.metrics import bootstrap_ci, median_or_none, settled_fraction, settling_ci
from gptd3.evaluation.parallel import one_thread, pmap
from gptd3.evaluation.validation import ValidationSet
from gptd3.models import gp
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.saved import load_model
from gptd3.rl.train import TrainJob
from gptd3.robot.scenario import STARTS


@dataclasses.dataclass(frozen=True)
class Setting:
    """One point of the sweep: its overrides, a short label for file and job names, the resulting config."""

    label: str
    overrides: dict[str, Any]
    cfg: Config
    ablation: str = "paper"
    """The TD3_1 ablation trained (:data:`gptd3.evaluation.ablations.ABLATIONS`)."""


def validation_config(setting: Setting, base: Config) -> Config:
    """The config a setting's policies are validated under: the setting's, with the randomisation of the
    profile (``base``), so that every setting of a sweep meets the same validation scenarios, those stage 03
    selects on, even when the sweep changes the training randomisation."""
    s1 = setting.cfg.stage1.model_copy(
        update={"randomisation": base.stage1.randomisation, "validation": base.stage1.validation}
    )
    return setting.cfg.model_copy(update={"stage1": s1})


def evaluate_setting(
    setting: Setting, jobs: Sequence[TrainJob], predictor, family: str = "td3_1", base: Config | None = None
) -> dict:
    """Each seed's policy from both test starts on the GP backend and on the validation scenarios (the
    training distribution stage 03 selects on: :func:`validation_config` of ``base``, default the setting's
    own config); per-seed metrics and medians with bootstrap 95 % intervals over seeds."""
    policies = {j.name: _controller(setting.cfg, family, j.model_path, j.name, setting.ablation) for j in jobs}
    val_cfg = setting.cfg if base is None else validation_config(setting, base)
    vset = ValidationSet(val_cfg, predictor)
    rows = tracking.evaluate(setting.cfg, {family: policies}, predictor, backends=("gp",), keep_traces=False)
    by = {(r["controller"], r["start"]): r for r in rows}
    grid_paths = setting.cfg.evaluate.grid.plant_paths
    grids = {p: grid_fractions(setting.cfg, predictor, {family: policies}, p, "gp") for p in grid_paths}
    val_steps: dict[str, list] = {}
    per_seed = []
    for j in jobs:
        entry: dict[str, Any] = {"seed": j.seed, "job": j.name}
        for start in STARTS:
            r = by[(j.name, start)]
            step = None if r["settling_step"] is None else int(r["settling_step"])
            entry[start] = {"settling_step": step, "settled": step is not None, "iae": float(r["iae"])}
        val_steps[j.name] = vset.settling_steps(policies[j.name])
        entry["validation_settled_fraction"] = vset.score({j.name: val_steps[j.name]})["settled_fraction"]
        entry["grids"] = {p: g[j.name] for p, g in grids.items()}
        per_seed.append(entry)
    starts = {}
    horizon = setting.cfg.scenario.episode_steps
    for start in STARTS:
        steps = [e[start]["settling_step"] for e in per_seed]
        iaes = [e[start]["iae"] for e in per_seed]
        starts[start] = {
            "settling_step_median": median_or_none(steps),
            "settling_step_ci95": settling_ci(steps, horizon),
            "settled_fraction": settled_fraction(steps),
            "iae_median": float(median_or_none(iaes)),
            "iae_ci95": bootstrap_ci(iaes),
        }
    fractions = [e["validation_settled_fraction"] for e in per_seed]
    pooled = vset.score(val_steps)
    return {
        "label": setting.label,
        "overrides": setting.overrides,
        "ablation": setting.ablation,
        "ablation_description": ablation(setting.ablation).description,
        "seeds": [j.seed for j in jobs],
        "per_seed": per_seed,
        "starts": starts,
        "validation": {
            "episodes": val_cfg.stage1.validation.scenarios,
            "feasible": len(vset.feasible),
            "settled_fraction_mean": float(sum(fractions) / len(fractions)),
            "settled_fraction_ci95": bootstrap_ci(fractions, stat=np.mean),
            # stage 03's scores of the seeds together: the settled share's interval redraws seeds and
            # scenarios; rliable's IQM of the speed score with its stratified bootstrap
            "settled_fraction_ci95_two_way": pooled["ci95"],
            "speed_iqm": pooled["speed_iqm"],
            "speed_iqm_ci95": pooled["speed_iqm_ci95"],
            "settling_step_median": pooled["settling_step_median"],
        },
        "grids": {p: _over_seeds([e["grids"][p] for e in per_seed]) for p in grids},
    }


def _over_seeds(per_seed: list[float]) -> dict:
    """A per-seed settled fraction's mean over seeds with a bootstrap 95 % interval, and the seeds' values."""
    return {
        "settled_fraction_mean": float(np.mean(per_seed)),
        "settled_fraction_ci95": bootstrap_ci(per_seed, stat=np.mean),
        "per_seed": per_seed,
    }


def grid_fractions(cfg: Config, predictor, controllers: dict, path: str, backend: str) -> dict[str, float]:
    """Each controller's settled fraction on the start grid of ``path`` on ``backend``, over the grid's feasible
    starts (:func:`~gptd3.evaluation.generalisation.grid_feasibility`, as the evaluate stage counts them), with
    ``evaluate.grid.plant_noise_runs`` noise runs per start on the true plant: ``{run name: fraction}``."""
    feasible = grid_feasibility(cfg, predictor, path, backend)
    starts = [s for s in grid_starts(cfg) if feasible[tuple(s)]["feasible"]]
    rows = tracking.evaluate(
        cfg,
        controllers,
        predictor,
        starts,
        (backend,),
        path,
        keep_traces=False,
        noise_runs=cfg.evaluate.grid.plant_noise_runs,
    )
    names = [n for per in controllers.values() for n in per]
    return {n: settled_fraction([r["settling_step"] for r in rows if r["controller"] == n]) for n in names}


def _controller(cfg: Config, family: str, model_path: Path, name: str, ablation_name: str = "paper"):
    if family == "td3_residual":
        return ResidualController(load_model(model_path), name, cfg)
    if ablation_name != "paper":
        return AblationController(load_model(model_path), name, ablation(ablation_name))
    return PolicyController(load_model(model_path), name)


GRID_CONDITION = "{} grid, feasible starts"
"""The name of a path's start-grid condition on the true plant (summaries before the grids counted the feasible
starts alone named it ``"<path> grid"``, over every start)."""


def plant_conditions(cfg: Config, robustness: bool = True) -> list[str]:
    """The true-plant conditions :func:`plant_scores` reports, in order: both test starts, the start grid
    of each ``evaluate.grid.plant_paths`` path and, with ``robustness``, each change of
    ``evaluate.robustness.changes``."""
    grids = [GRID_CONDITION.format(p) for p in cfg.evaluate.grid.plant_paths]
    return [*STARTS, *grids, *(cfg.evaluate.robustness.changes if robustness else ())]


def plant_scores(
    cfg: Config,
    gp_path: str,
    family: str,
    model_path: str,
    name: str,
    ablation_name: str = "paper",
    robustness: bool = True,
) -> dict[str, float]:
    """One policy's settled fraction on the true plant under every condition of :func:`plant_conditions`:
    each test start (``stage1.eval_plant_episodes`` noise runs), the evaluation's start grid of each
    ``evaluate.grid.plant_paths`` path over its feasible starts on the plant (:func:`grid_fractions`) and, with
    ``robustness``, each robustness change (both starts). These are the evaluate stage's test conditions:
    reported, never used to choose."""
    one_thread()
    predictor = FastGPPredictor(gp.load_models(gp_path))
    ctrl = {family: {name: _controller(cfg, family, Path(model_path), name, ablation_name)}}

    def frac(rows: list[dict]) -> float:
        return settled_fraction([r["settling_step"] for r in rows])

    rows = tracking.evaluate(cfg, ctrl, predictor, backends=("plant",), keep_traces=False)
    out = {s: frac([r for r in rows if r["start"] == s]) for s in STARTS}
    for p in cfg.evaluate.grid.plant_paths:
        out[GRID_CONDITION.format(p)] = grid_fractions(cfg, predictor, ctrl, p, "plant")[name]
    for label, change in cfg.evaluate.robustness.changes.items() if robustness else ():
        out[label] = frac(
            tracking.evaluate(cfg, ctrl, predictor, backends=("plant",), change=change, keep_traces=False)
        )
    return out


def add_plant_scores(
    settings: Sequence[Setting],
    jobs: dict[str, list[TrainJob]],
    evaluated: list[dict],
    paths: Paths,
    family: str,
    workers: int,
    robustness: bool = True,
) -> None:
    """Score every trained policy with :func:`plant_scores` (in parallel over policies) and add, per setting,
    ``plant: {condition: {settled_fraction_mean, settled_fraction_ci95, per_seed}}``."""
    tasks = [
        (s.cfg, str(paths.gp_models), family, str(j.model_path), j.name, s.ablation, robustness)
        for s in settings
        for j in jobs[s.label]
    ]
    scores = iter(pmap(plant_scores, tasks, workers, desc="true plant"))
    for s, entry in zip(settings, evaluated, strict=True):
        per_seed = [next(scores) for _ in jobs[s.label]]
        entry["plant"] = {c: _over_seeds([p[c] for p in per_seed]) for c in plant_conditions(s.cfg, robustness)}
