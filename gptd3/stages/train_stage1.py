"""Stage 03 ``train_stage1``: the learned controller families trained in the GP virtual environment, then
every compared controller (baselines, learned and the training-dynamics variants) from both test starts
on every backend: recordings, figures and ``stage1.json``.

Training runs in two rounds. First the three training-dynamics variants (GP means, posterior function
samples, randomised actuators and paths) on ``stage1.variant_seeds``, with the TD3_1 ablations of the
evaluate stage's table (nominal-model and literal-reward TD3_1, into ``models/stage1/ablations``); the
default TD3_1's dynamics is then chosen on validation scenarios (:mod:`gptd3.evaluation.selection`)
unless ``stage1.train_dynamics`` names one. Second, the default TD3_1 on the remaining ``stage1.seeds``
and the residual TD3_1 (Kanayama plus a bounded learned correction) in the chosen dynamics."""

from __future__ import annotations

import shutil
import time

import pandas as pd

from gptd3 import gp as gp_mod
from gptd3.config import TRAIN_DYNAMICS, Config, save_resolved
from gptd3.control import build_controllers, families
from gptd3.evaluation import tracking
from gptd3.evaluation.selection import select_dynamics
from gptd3.figures.common import plot_learning_curves
from gptd3.figures.tracking import plot_fig7
from gptd3.io import atomic_path, read_json, write_json
from gptd3.palette import color_of
from gptd3.paths import Paths
from gptd3.recording import record_tracking
from gptd3.rl.jobs import selection_path, tracking_jobs
from gptd3.rl.runner import run_jobs
from gptd3.scenario import settling_bound_steps, stage1_target
from gptd3.stages.common import StageResult, save_figures, summary_table, write_curves_csv, write_metrics


def bounds(cfg: Config) -> dict[str, dict[str, int]]:
    """Physical lower bounds on settling from each test start: at the wheel limit and at TD3_1's range."""
    target = stage1_target(cfg)
    speeds = {
        "bound_steps": cfg.robot.v_max_m_s,
        "bound_steps_action_range": cfg.robot.wheel_radius_m * cfg.stage1.action_range,
    }
    return {
        key: {s: settling_bound_steps(target, cfg.scenario.starts[s], v) for s in tracking.STARTS}
        for key, v in speeds.items()
    }


def train_all(cfg: Config, paths: Paths, predictor) -> tuple[dict, list[dict], list]:
    """Train the training-dynamics variants and the ablations, choose the default TD3_1's dynamics on
    validation, then train the default TD3_1 (its seeds that the chosen variant has not trained already)
    and the residual TD3_1.

    Returns the selection (as in ``stage1.json``), the training summaries and every job.
    """
    s1 = cfg.stage1
    variants = {v: tracking_jobs(cfg, paths, v) for v in TRAIN_DYNAMICS}
    ablations = [j for f in families("ablation") for j in f.jobs(cfg, paths)]  # their dynamics are fixed
    summary = run_jobs(
        [j for js in variants.values() for j in js] + ablations,
        s1.workers,
        desc="TD3_1 dynamics variants and ablations",
        configured=cfg.runner,
    )
    selection = select_dynamics(cfg, predictor, variants)
    write_json(selection_path(paths), selection)
    trained = {j.seed: j for j in variants[selection["chosen"]]}
    default = tracking_jobs(cfg, paths)
    for j in default:  # the chosen variant already trained these seeds: the same training, so its models
        if j.seed in trained:
            src = trained[j.seed]
            with atomic_path(j.model_path) as tmp:
                shutil.copyfile(src.model_path, tmp)
            write_json(j.curve_path, read_json(src.curve_path) | {"name": j.name, "copied_from": src.name})
            summary.append({"name": j.name, "seed": j.seed, "copied_from": src.name})
    residual = tracking_jobs(cfg, paths, "residual")
    rest = [j for j in default if j.seed not in trained] + residual
    summary += run_jobs(rest, s1.workers, desc="TD3_1 and residual TD3_1 seeds", configured=cfg.runner)
    return selection, summary, [j for js in variants.values() for j in js] + ablations + default + residual


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train every learned family (resuming from checkpoints), evaluate all controllers, write the outputs."""
    t0 = time.perf_counter()
    s1 = cfg.stage1
    paths.require(paths.gp_models, "fit_gp", "GP models")
    predictor = gp_mod.FastGPPredictor(gp_mod.load_models(paths.gp_models, cfg.robot_names))
    selection, train_summary, jobs = train_all(cfg, paths, predictor)
    t_train = time.perf_counter() - t0
    save_resolved(cfg, paths.stage1_dir / "config.json")

    ctrls = build_controllers(cfg, paths, kinds=("baseline", "learned", "variant"))
    rows = tracking.evaluate(cfg, ctrls, predictor)
    summary = tracking.summarise(rows)
    b = bounds(cfg)
    metrics = {
        **b,
        **summary,
        "families": list(summary),
        "profile": cfg.profile,
        "seeds": list(s1.seeds),
        "total_steps": s1.total_steps,
        "reward_variant": s1.reward.variant,
        "settle_tol_m": cfg.scenario.settle_tol_m,
        "settle_dwell_s": cfg.scenario.settle_dwell_s,
        "train_dynamics": selection,
        "randomisation": s1.randomisation.model_dump(mode="json"),
        "residual_bound": s1.residual_bound,
        "variant_seeds": list(s1.variant_seeds),
        "training": train_summary,
        "train_seconds": round(t_train, 1),
    }
    curves = {j.name: read_json(j.curve_path) for j in jobs}
    write_curves_csv(curves, paths.plots / "stage1_curves.csv")
    curves = {j.name: curves[j.name] for j in tracking_jobs(cfg, paths)}
    label = f"TD3_1 ({selection['chosen']} GP dynamics, {len(curves)} seeds)"
    compared = {f.name for f in families("baseline", "learned")}  # figures and recording leave the variants out
    shown = [r for r in rows if r["family"] in compared]
    figures = {
        "stage1_fig7": plot_fig7(shown, cfg, b["bound_steps"], backend="gp"),
        "stage1_fig7_plant": plot_fig7(shown, cfg, b["bound_steps"], backend="plant"),
        "stage1_learning_curves": plot_learning_curves(
            {label: curves},
            f"TD3_1 episode return over {len(curves)} seeds ({cfg.profile} profile)",
            colors={label: color_of("td3_1")},
        ),
    }
    save_figures(figures, paths)
    record_tracking(shown, cfg, paths.recordings / "stage1.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_metrics(cfg, paths, "stage1", metrics)
    tables = {
        "summary": summary_table(summary, metrics["families"]),
        "selection": pd.DataFrame(
            [
                {"variant": v, **{k: d[k] for k in ("settled_fraction", "settling_step_median")}, **d["per_seed"]}
                for v, d in selection["variants"].items()
            ]
        ),
    }
    return StageResult(metrics, tables, figures, metrics["wall_seconds"], episodes=rows, policies=ctrls)
