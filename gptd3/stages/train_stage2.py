"""Stage 04 ``train_stage2``: the learned formation methods (TD3_2 shared by the followers on the frozen
TD3_1, DDPG and TD3 from scratch) and the ablation of the evaluate stage's table (TD3_2 without the TD3_1
action), then every method (with TD3_1 alone and the classical law) on both
backends: recordings, figures and ``stage2.json``."""

from __future__ import annotations

import time

import pandas as pd

from gptd3.agents.formations import learned_jobs, method_runs
from gptd3.core.config import Config, save_resolved
from gptd3.core.io import read_json
from gptd3.core.paths import Paths
from gptd3.evaluation import formation_rollouts as feval
from gptd3.models import gp as gp_mod
from gptd3.rl.runner import run_jobs
from gptd3.stages.common import StageResult, save_figures, write_curves_csv, write_metrics
from gptd3.viz.figures.common import plot_learning_curves
from gptd3.viz.figures.formation import plot_fig8, plot_fig9
from gptd3.viz.layouts import record_formation


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train every learned method's runs, evaluate all methods, write the outputs."""
    t0 = time.perf_counter()
    s2 = cfg.stage2
    gp_mod.load_models(paths.require(paths.gp_models, "fit_gp", "GP models"), cfg.robot_names)  # checked first
    jobs_of = learned_jobs(cfg, paths, "learned")
    ablations = [j for js in learned_jobs(cfg, paths, "ablation").values() for j in js]  # the evaluate stage's table
    jobs = [j for js in jobs_of.values() for j in js] + ablations
    train_summary = run_jobs(jobs, s2.workers, desc="TD3_2, DDPG/TD3 baselines, ablation", configured=cfg.runner)
    t_train = time.perf_counter() - t0
    save_resolved(cfg, paths.stage2_dir / "config.json")

    runs = method_runs(cfg, paths)
    rows = feval.evaluate(cfg, paths, runs)
    metrics = feval.summarise(rows)
    metrics.update(
        methods=list(dict.fromkeys(r.method for r in runs)),
        profile=cfg.profile,
        seeds=list(s2.seeds),
        baseline_seeds=list(s2.baseline_seeds),
        total_steps=s2.total_steps,
        training=train_summary,
        train_seconds=round(t_train, 1),
    )
    figures = _figures(cfg, paths, jobs_of, metrics, rows)
    save_figures(figures, paths)
    record_formation(rows, cfg.scenario, cfg.formation, paths.recordings / "stage2.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_metrics(paths, "stage2", metrics)
    tables = {"summary": _summary_table(metrics), "improvement": pd.DataFrame(metrics["improvement"]).T}
    return StageResult(
        metrics, tables, figures, metrics["wall_seconds"], episodes=rows, policies={"runs": {r.name: r for r in runs}}
    )


def _figures(cfg: Config, paths: Paths, jobs_of: dict, metrics: dict, rows: list) -> dict:
    """Fig. 5 (the learned methods' learning curves), Fig. 8 on the GP backend and on the plant and Fig. 9;
    writes every learned run's curve to ``stage2_curves.csv`` on the way."""
    curves = {m: {j.name: read_json(j.curve_path) for j in js} for m, js in jobs_of.items()}
    write_curves_csv({n: c for per in curves.values() for n, c in per.items()}, paths.plots / "stage2_curves.csv")
    n_followers = len(cfg.formation.slots_m)
    figures = {
        "stage2_fig5": plot_learning_curves(
            curves,
            f"Formation task: episode total reward of the {n_followers} followers ({cfg.profile} profile)",
            smooth=5,
            step_scale=1.0 / n_followers,
            xlabel="learning steps (formation control steps; each gives one transition per follower)",
        ),
        "stage2_fig8": plot_fig8(metrics, backend="gp"),
        "stage2_fig8_plant": plot_fig8(metrics, backend="plant"),
        "stage2_fig9": plot_fig9(rows, cfg.formation, steps=(240, 960, 1920, 2600)),
    }
    return figures


def _summary_table(metrics: dict) -> pd.DataFrame:
    """One row per (method, backend): its run count, median total reward and mean errors."""
    return pd.DataFrame(
        [
            {
                "method": m,
                "backend": b,
                "runs": d["n_runs"],
                "total_reward_median": d["total_reward_median"],
                "mean_e_d": d["mean_e_d"],
                "mean_e_c": d["mean_e_c"],
                "mean_e_c_k960": d["mean_e_c_k960"],
            }
            for m in metrics["methods"]
            for b, d in metrics[m].items()
        ]
    )
