"""Robustness on the true plant: a sensor-noise sweep, named physical changes of the robots or the floor
(weaker motors, worn tyres, payload, a slippery floor, swapped robot builds) and their hardest
combination, for the stage-1 controllers and the stage-2 methods (parallel over conditions)."""

from __future__ import annotations

from gptd3.agents.formations import FormationRun
from gptd3.core.config import Config, PlantChange
from gptd3.core.paths import Paths
from gptd3.evaluation import formation_rollouts as formation
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.generalisation import compared
from gptd3.evaluation.parallel import one_thread, pmap
from gptd3.evaluation.reachability import feasibility, outrun, true_top_speed
from gptd3.robot.scenario import STARTS, stage1_target

HARDEST = "hardest"
TRACKING_KEYS = ("settled_fraction", "settling_step_median", "iae_median", "final_error_median")
FORMATION_KEYS = ("total_reward_median", "mean_e_d", "mean_e_c", "final_e_d", "contacts")
IMPROVEMENT_KEYS = (
    "e_c_reduction_pct_median",
    "e_c_reduction_pct_ci95",
    "total_reward_delta_median",
    "total_reward_delta_ci95",
)


def conditions(cfg: Config) -> list[tuple[str, str, PlantChange]]:
    """(sweep, label, change of the true plant) for every robustness condition."""
    rb = cfg.evaluate.robustness
    out = [("noise", f"{f:g}", PlantChange(speed_noise_frac=f)) for f in rb.noise_fracs]
    out += [("change", label, change) for label, change in rb.changes.items()]
    out.append((HARDEST, HARDEST, rb.hardest))
    return out


def _tracking_task(cfg: Config, root: str, sweep: str, label: str, change: PlantChange) -> tuple:
    predictor, ctrls = compared(cfg, root)
    hardest = sweep == HARDEST
    rows = tracking.evaluate(
        cfg,
        ctrls,
        predictor,
        backends=("plant",),
        change=change,
        keep_traces=hardest,
    )
    summ = tracking.summarise(rows)
    entry = {fam: {s: {k: d["plant"][k] for k in TRACKING_KEYS} for s, d in per.items()} for fam, per in summ.items()}
    return sweep, label, entry, rows if hardest else []


def _formation_task(
    cfg: Config, root: str, runs: list[FormationRun], sweep: str, label: str, change: PlantChange
) -> tuple:
    one_thread()
    hardest = sweep == HARDEST
    rows = formation.evaluate(cfg, Paths(root), runs, backends=("plant",), change=change, keep_traces=hardest)
    summ = formation.summarise(rows)
    entry = {m: {k: summ[m]["plant"][k] for k in FORMATION_KEYS} for m in dict.fromkeys(r.method for r in runs)}
    if "plant" in summ["improvement"]:
        entry["improvement"] = {k: summ["improvement"]["plant"][k] for k in IMPROVEMENT_KEYS}
    return sweep, label, entry, rows if hardest else []


def _sweep(fn, tasks: list[tuple], workers: int, desc: str) -> tuple[dict, list[dict]]:
    out: dict = {}
    hardest_rows: list = []
    for sweep, label, entry, rows in pmap(fn, tasks, workers, desc=desc):
        out.setdefault(sweep, {})[label] = entry
        hardest_rows += rows
    return out, hardest_rows


def feasibility_under_changes(cfg: Config) -> dict:
    """``{sweep: {label: {start: feasibility}}}``: whether the test path can be settled on from each test
    start by the true robot under each condition (its top speed in the changed steady state,
    :func:`~gptd3.evaluation.reachability.feasibility`)."""
    robot, target = cfg.stage1.eval_robot, stage1_target(cfg.scenario)
    out: dict = {}
    for sweep, label, change in conditions(cfg):
        v_max = true_top_speed(cfg, robot, change)
        b = outrun(target, v_max)["lag_bound_m"]
        out.setdefault(sweep, {})[label] = {
            s: feasibility(cfg.scenario, target, cfg.scenario.starts[s], v_max, b) for s in STARTS
        }
    return out


def tracking_robustness(cfg: Config, paths: Paths) -> tuple[dict, list[dict]]:
    """Stage-1 controllers from both starts on the plant under every condition; also the episodes (with
    traces) of the hardest case."""
    tasks = [(cfg, str(paths.root), *c) for c in conditions(cfg)]
    return _sweep(_tracking_task, tasks, cfg.evaluate.workers, "stage-1 robustness")


def formation_robustness(cfg: Config, paths: Paths, runs: list[FormationRun]) -> tuple[dict, list[dict]]:
    """Formation runs on the plant under every condition; also the episodes of the hardest case."""
    tasks = [(cfg, str(paths.root), runs, *c) for c in conditions(cfg)]
    return _sweep(_formation_task, tasks, cfg.evaluate.workers, "stage-2 robustness")
