"""Stage 03 ``train_stage1``: the learned controller families trained in the GP virtual environment, then
every compared controller (baselines and learned) from both test starts on both backends: recordings,
figures and ``stage1.json``."""

from __future__ import annotations

import time

from gptd3 import gp as gp_mod
from gptd3.config import Config, save_resolved
from gptd3.control import build_controllers, families
from gptd3.evaluation import tracking
from gptd3.figures.common import plot_learning_curves
from gptd3.figures.tracking import plot_fig7
from gptd3.io import read_json, write_json
from gptd3.palette import color_of
from gptd3.paths import Paths
from gptd3.recording import record_tracking
from gptd3.rl.runner import run_jobs
from gptd3.scenario import settling_bound_steps, stage1_target
from gptd3.stages.common import StageResult, save_figures, summary_table, write_curves_csv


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


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train every learned family (resuming from checkpoints), evaluate all controllers, write the outputs."""
    t0 = time.perf_counter()
    s1 = cfg.stage1
    paths.require(paths.gp_models, "fit_gp", "GP models")
    predictor = gp_mod.FastGPPredictor(gp_mod.load_models(paths.gp_models))
    jobs = [j for fam in families("learned") for j in fam.jobs(cfg, paths)]
    train_summary = run_jobs(jobs, s1.workers, desc="TD3_1 seeds")
    t_train = time.perf_counter() - t0
    save_resolved(cfg, paths.stage1_dir / "config.json")

    ctrls = build_controllers(cfg, paths)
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
        "training": train_summary,
        "train_seconds": round(t_train, 1),
    }
    curves = {j.name: read_json(j.curve_path) for j in jobs}
    write_curves_csv(curves, paths.plots / "stage1_curves.csv")
    label = f"TD3_1 (GP env, {len(curves)} seeds)"
    figures = {
        "stage1_fig7": plot_fig7(rows, cfg, b["bound_steps"], backend="gp"),
        "stage1_fig7_plant": plot_fig7(rows, cfg, b["bound_steps"], backend="plant"),
        "stage1_learning_curves": plot_learning_curves(
            {label: curves},
            f"TD3_1 episode return over {len(curves)} seeds ({cfg.profile} profile)",
            colors={label: color_of("td3_1")},
        ),
    }
    save_figures(figures, paths)
    record_tracking(rows, cfg, paths.recordings / "stage1.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_json(paths.metric("stage1"), metrics)
    tables = {"summary": summary_table(summary, metrics["families"])}
    return StageResult(metrics, tables, figures, metrics["wall_seconds"], episodes=rows, policies=ctrls)
