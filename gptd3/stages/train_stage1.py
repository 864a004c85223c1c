"""Stage 03 ``train_stage1``: the learned controller families trained in the GP virtual environment, then
every compared controller (baselines, learned and the training-dynamics variants) from both test starts
on every backend: recordings, figures and ``stage1.json``.

Training runs in two rounds. First the three training-dynamics variants (GP means, posterior function
samples, randomised actuators and paths) of TD3_1 and of the residual TD3_1 (Kanayama plus a bounded
learned correction) on ``stage1.variant_seeds``, with the TD3_1 ablations of the evaluate stage's table
(nominal-model and literal-reward TD3_1, into ``models/stage1/ablations``); each family's dynamics is
then chosen on the blind validation set (:mod:`gptd3.evaluation.selection`) unless
``stage1.train_dynamics`` names one. Second, the default TD3_1 on the remaining ``stage1.seeds`` in the
chosen dynamics."""

from __future__ import annotations

import shutil
import time

from gptd3.agents.jobs import SELECTED, VARIANT_OF, selection_path, tracking_jobs
from gptd3.agents.trackers import PolicyController, ResidualController, build_controllers, families
from gptd3.core.config import TRAIN_DYNAMICS, Config, save_resolved
from gptd3.core.io import atomic_path, read_json, write_json
from gptd3.core.paths import Paths
from gptd3.core.progress import Progress
from gptd3.envs.dynamics import evaluated_backends
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.reachability import feasibility, gp_top_speed, outrun, true_top_speed
from gptd3.evaluation.selection import select_dynamics, selection_table
from gptd3.evaluation.validation import ValidationSet
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.runner import run_jobs
from gptd3.rl.saved import load_model
from gptd3.rl.train import TrainJob
from gptd3.robot.scenario import STARTS, settling_bound_steps, stage1_target
from gptd3.stages.common import StageResult, save_figures, summary_table, write_curves_csv, write_metrics
from gptd3.viz.figures.common import plot_learning_curves
from gptd3.viz.figures.tracking import plot_fig7
from gptd3.viz.layouts import record_tracking
from gptd3.viz.palette import color_of


def bounds(cfg: Config) -> dict[str, dict[str, int]]:
    """Physical lower bounds on settling from each test start: at the wheel limit and at TD3_1's range."""
    target = stage1_target(cfg.scenario)
    speeds = {
        "bound_steps": cfg.robot.v_max_m_s,
        "bound_steps_action_range": cfg.robot.wheel_radius_m * cfg.stage1.action_range,
    }
    return {
        key: {s: settling_bound_steps(target, cfg.scenario.starts[s], v) for s in STARTS} for key, v in speeds.items()
    }


def test_feasibility(cfg: Config, predictor) -> dict[str, dict[str, dict]]:
    """``{start: {backend: feasibility}}`` of the test path from each test start, for the evaluated robot's
    top speed on each backend (its GP model on ``gp``, the true robot's steady state on the plants): the
    per-scenario bound the stage-1 tables divide the settling step by."""
    robot = cfg.stage1.eval_robot
    target = stage1_target(cfg.scenario)
    speeds = {"gp": gp_top_speed(cfg, predictor, robot), "true": true_top_speed(cfg, robot)}
    runs = {k: outrun(target, v)["lag_bound_m"] for k, v in speeds.items()}
    out: dict = {}
    for s in STARTS:
        for b in evaluated_backends(cfg.plant):
            k = "gp" if b == "gp" else "true"
            out.setdefault(s, {})[b] = feasibility(cfg.scenario, target, cfg.scenario.starts[s], speeds[k], runs[k])
    return out


def _copy_model(src: TrainJob, dst: TrainJob) -> dict:
    """The chosen variant already trained this seed: the same training, so its model and curve are the
    default family's."""
    with atomic_path(dst.model_path) as tmp:
        shutil.copyfile(src.model_path, tmp)
    write_json(dst.curve_path, read_json(src.curve_path) | {"name": dst.name, "copied_from": src.name})
    return {"name": dst.name, "seed": dst.seed, "copied_from": src.name}


def _candidates(cfg: Config, jobs: list[TrainJob], residual: bool) -> dict:
    if residual:
        return {j.name: ResidualController(load_model(j.model_path), j.name, cfg) for j in jobs}
    return {j.name: PolicyController(load_model(j.model_path), j.name) for j in jobs}


def train_all(cfg: Config, paths: Paths, vset: ValidationSet) -> tuple[dict, list[dict], list]:
    """Train the training-dynamics variants of TD3_1 and of the residual TD3_1 and the ablations, choose
    each family's dynamics on the validation set, then train the default TD3_1 on its seeds that the
    chosen variant has not trained already (the default residual TD3_1's seeds are all trained).

    Returns the selection (``{family: selection}``, as in ``selection.json``), the training summaries and
    every job.
    """
    s1 = cfg.stage1
    variants = {fam: {v: tracking_jobs(cfg, paths, VARIANT_OF[fam] + v) for v in TRAIN_DYNAMICS} for fam in SELECTED}
    ablations = [j for f in families("ablation") for j in f.jobs(cfg, paths)]  # their dynamics are fixed
    trained_first = [j for by_v in variants.values() for js in by_v.values() for j in js]
    summary = run_jobs(
        trained_first + ablations, s1.workers, desc="TD3_1 dynamics variants and ablations", configured=cfg.runner
    )
    selection = {}
    with Progress(len(variants), "validation set", unit="family") as bar:
        for fam, by_v in variants.items():
            candidates = {v: _candidates(cfg, js, fam == "residual") for v, js in by_v.items()}
            selection[SELECTED[fam]] = select_dynamics(cfg, vset, candidates)
            bar.update(1)
    write_json(selection_path(paths), selection)
    rest, final = [], []
    for fam in SELECTED:
        trained = {j.seed: j for j in variants[fam][selection[SELECTED[fam]]["chosen"]]}
        for j in tracking_jobs(cfg, paths, fam):
            final.append(j)
            if j.seed in trained:
                summary.append(_copy_model(trained[j.seed], j))
            else:
                rest.append(j)
    summary += run_jobs(rest, s1.workers, desc="TD3_1 seeds", configured=cfg.runner)
    return selection, summary, trained_first + ablations + final


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train every learned family (resuming from checkpoints), evaluate all controllers, write the outputs."""
    t0 = time.perf_counter()
    paths.require(paths.gp_models, "fit_gp", "GP models")
    predictor = FastGPPredictor(gp_mod.load_models(paths.gp_models, cfg.robot_names))
    vset = ValidationSet(cfg, predictor)
    selection, train_summary, jobs = train_all(cfg, paths, vset)
    t_train = time.perf_counter() - t0
    save_resolved(cfg, paths.stage1_dir / "config.json")

    ctrls = build_controllers(cfg, paths, kinds=("baseline", "learned", "variant"))
    rows = tracking.evaluate(cfg, ctrls, predictor)
    summary = tracking.summarise(rows)
    b = bounds(cfg)
    metrics = _metrics(cfg, b, summary, selection, vset, predictor, train_summary, t_train)
    compared = {f.name for f in families("baseline", "learned")}  # figures and recording leave the variants out
    shown = [r for r in rows if r["family"] in compared]
    figures = _figures(cfg, paths, jobs, selection, shown, b)
    save_figures(figures, paths)
    record_tracking(shown, cfg.scenario, paths.recordings / "stage1.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_metrics(paths, "stage1", metrics)
    tables = {"summary": summary_table(summary, metrics["families"]), "selection": selection_table(selection)}
    return StageResult(metrics, tables, figures, metrics["wall_seconds"], episodes=rows, policies=ctrls)


def _metrics(
    cfg: Config,
    b: dict,
    summary: dict,
    selection: dict,
    vset: ValidationSet,
    predictor: FastGPPredictor,
    train_summary: list[dict],
    t_train: float,
) -> dict:
    """``stage1.json`` but its wall time: the bounds, the per-family summaries and what produced them."""
    s1 = cfg.stage1
    return {
        **b,
        **summary,
        "families": list(summary),
        "profile": cfg.profile,
        "seeds": list(s1.seeds),
        "total_steps": s1.total_steps,
        "reward_variant": s1.reward.variant,
        "settle_tol_m": cfg.scenario.settle_tol_m,
        "settle_dwell_s": cfg.scenario.settle_dwell_s,
        "train_dynamics": selection["td3_1"],
        "residual_dynamics": selection["td3_residual"],
        "validation_set": vset.describe(),
        "feasibility": test_feasibility(cfg, predictor),
        "randomisation": s1.randomisation.model_dump(mode="json"),
        "residual_bound": s1.residual_bound,
        "variant_seeds": list(s1.variant_seeds),
        "training": train_summary,
        "train_seconds": round(t_train, 1),
    }


def _figures(cfg: Config, paths: Paths, jobs: list[TrainJob], selection: dict, shown: list[dict], b: dict) -> dict:
    """Fig. 7 on the GP backend and on the plant, and the default TD3_1's learning curves; writes every
    job's curve to ``stage1_curves.csv`` on the way."""
    curves = {j.name: read_json(j.curve_path) for j in jobs}
    write_curves_csv(curves, paths.plots / "stage1_curves.csv")
    curves = {j.name: curves[j.name] for j in tracking_jobs(cfg, paths)}
    label = f"TD3_1 ({selection['td3_1']['chosen']} GP dynamics, {len(curves)} seeds)"
    return {
        "stage1_fig7": plot_fig7(shown, cfg.scenario, b["bound_steps"], backend="gp"),
        "stage1_fig7_plant": plot_fig7(shown, cfg.scenario, b["bound_steps"], backend="plant"),
        "stage1_learning_curves": plot_learning_curves(
            {label: curves},
            f"TD3_1 episode return over {len(curves)} seeds ({cfg.profile} profile)",
            colors={label: color_of("td3_1")},
        ),
    }
