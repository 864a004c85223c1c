"""Stage 05 ``evaluate``: the ablations, generalisation and robustness, in ``evaluate.json``.

Evaluates (training is done: the ablation families and methods of the registries, TD3_1 in the nominal
kinematic model, TD3_1 with the literal reward reading and TD3_2 without the TD3_1 action, are trained
by stages 03 and 04):

* generalisation: a grid of start poses around several leader paths (GP backend, and the true plant for
  the paths of ``evaluate.grid.plant_paths``), every compared stage-1 controller; whether the evaluated
  robot can keep up with each path at all (its top speed on the GP and on the true robot); and every
  compared controller on the blind validation set that chose the learned families' training dynamics
  (every seed); each grid and condition with its feasibility;
* robustness on the true plant: a sensor-noise sweep and named physical changes (weaker motors, worn
  tyres, payload, a slippery floor, swapped builds) and their hardest combination, for the stage-1
  controllers and the formation methods marked for it;
* the value of the GP model (GP-trained vs nominal-trained TD3_1) and the residual-policy question (TD3_2
  with vs without the TD3_1 action).

The claims table and the report are rendered from these metrics by the next stage, ``report``.
"""

from __future__ import annotations

import time

from gptd3.agents.formations import METHODS, method_runs, methods
from gptd3.agents.trackers import families
from gptd3.core.config import Config
from gptd3.core.paths import Paths
from gptd3.evaluation import formation_rollouts as feval
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.generalisation import generalisation, improvements, validation
from gptd3.evaluation.parallel import shared_pools
from gptd3.evaluation.reachability import reachability
from gptd3.evaluation.robustness import feasibility_under_changes, formation_robustness, tracking_robustness
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.scenario import STARTS, leader_trajectory
from gptd3.stages.common import StageResult, save_figures, write_metrics
from gptd3.viz.figures import evaluation as figs
from gptd3.viz.layouts import record_hardest


def ablations(cfg: Config, paths: Paths, stage1: dict, stage2: dict) -> tuple[dict, dict]:
    """Evaluate the ablations: ``stage1_ablations`` and ``residual``."""
    abl_fams = families("ablation")
    predictor = FastGPPredictor(gp_mod.load_models(paths.gp_models, cfg.robot_names))
    rows = tracking.evaluate(cfg, {f.name: f.build(cfg, paths) for f in abl_fams}, predictor, keep_traces=False)
    stage1_ablations = {"td3_1": {s: stage1["td3_1"][s] for s in STARTS}, **tracking.summarise(rows)}
    residual = {"with_action": stage2["improvement"]}
    for m in methods("ablation"):
        ablated = m.runs(cfg, paths)
        seeds = {r.seed for r in ablated}
        base = [r for r in METHODS[m.improves_on].runs(cfg, paths) if r.seed in seeds]
        summ = feval.summarise(feval.evaluate(cfg, paths, base + ablated, keep_traces=False))
        residual["without_action"] = summ["improvements"][m.name]
    return stage1_ablations, residual


@shared_pools()  # its sweeps share one set of worker processes
def run(cfg: Config, paths: Paths) -> StageResult:
    """Train the ablations, run every evaluation, write evaluate.json, figures and the recording."""
    t0 = time.perf_counter()
    ev = cfg.evaluate
    stage1, stage2 = paths.read_metric("stage1"), paths.read_metric("stage2")
    stage1_ablations, residual = ablations(cfg, paths, stage1, stage2)
    gen = generalisation(cfg, paths)
    val = validation(cfg, paths)
    reach = reachability(cfg, FastGPPredictor(gp_mod.load_models(paths.gp_models)))
    rob1, hardest1 = tracking_robustness(cfg, paths)
    rob_runs = [r for r in method_runs(cfg, paths) if METHODS[r.method].robustness]
    rob2, hardest2 = formation_robustness(cfg, paths, rob_runs)
    rb = ev.robustness
    metrics = {
        "profile": cfg.profile,
        "k_e": cfg.stage1.reward.k_e,
        "seeds": {
            "stage1": list(cfg.stage1.seeds),
            "stage2": list(cfg.stage2.seeds),
            "baselines": list(cfg.stage2.baseline_seeds),
            "ablations": ev.ablations.model_dump(mode="json"),
        },
        "stage1_ablations": stage1_ablations,
        "residual": residual,
        "generalisation": gen,
        "reachability": reach,
        "validation": {"episodes": cfg.stage1.validation.scenarios, "families": val, "improvement": improvements(val)},
        "robustness": {
            "stage1": rob1,
            "stage2": rob2,
            "feasibility": feasibility_under_changes(cfg),
            "conditions": {
                "plant": cfg.plant.backend,
                "noise_fracs": list(rb.noise_fracs),
                "changes": {k: c.model_dump(mode="json") for k, c in rb.changes.items()},
                "mismatch": dict(rb.mismatch),
                "hardest": rb.hardest.model_dump(mode="json"),
            },
        },
    }
    figures = {
        "evaluate_generalisation": figs.plot_generalisation(
            gen, {p: leader_trajectory(cfg.scenario, p).pos for p in (*ev.paths, *ev.grid.plant_paths)}
        ),
        "evaluate_robustness": figs.plot_robustness(metrics["robustness"]),
        "evaluate_gp_value": figs.plot_gp_value(stage1_ablations),
    }
    save_figures(figures, paths)
    record_hardest(cfg.scenario, cfg.formation, hardest1, hardest2, paths.recordings / "evaluate.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_metrics(paths, "evaluate", metrics)
    return StageResult(metrics, {}, figures, metrics["wall_seconds"], episodes=hardest1 + hardest2)
