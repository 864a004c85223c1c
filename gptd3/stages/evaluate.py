"""Stage 05 ``evaluate``: every paper claim beside ours, generalisation, robustness, ablations, the report.

Reads the models and metrics of stages 02-04, trains the ablations (TD3_1 in the nominal kinematic model,
TD3_1 with the literal reward reading, TD3_2 without the TD3_1 action), then evaluates:

* generalisation: a grid of start poses around three leader paths (GP backend), TD3_1 vs PID vs Kanayama;
* robustness on the true plant: sensor noise, actuator gain loss, actuator-map mismatch, for stage 1
  (TD3_1 vs PID vs Kanayama) and stage 2 (GPTD3 vs TD3_1 vs the classical law);
* the value of the GP model (GP-trained vs nominal-trained TD3_1 on the plant) and the residual-policy
  question (TD3_2 with vs without the TD3_1 action);

and writes ``reports/metrics/evaluate.json`` (every number of the report), ``reports/REPORT.md``,
``reports/results.md`` (the README's results section), figures and ``reports/recordings/evaluate.rrd``.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import sys
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from tqdm import tqdm

from gptd3 import gp as gp_mod
from gptd3 import report
from gptd3.config import Config, save_resolved
from gptd3.figures import evaluation as figs
from gptd3.figures.common import save_figure
from gptd3.io import atomic_path, read_json, write_json
from gptd3.paths import Paths
from gptd3.rl.train import load_model, run_jobs
from gptd3.scenario import leader_trajectory
from gptd3.stages import train_stage1 as s1_mod
from gptd3.stages import train_stage2 as s2_mod
from gptd3.stages.common import StageResult

log = logging.getLogger(__name__)


# --------------------------------------------------------------------------------------------------
# Ablation training
# --------------------------------------------------------------------------------------------------


def ablation_jobs(cfg: Config, paths: Paths) -> dict[str, list]:
    """Training jobs of the three ablations (models under ``models/ablations``)."""
    ab = cfg.evaluate.ablations
    out = paths.ablation_dir
    literal = dataclasses.replace(cfg.stage1.reward, variant="literal")
    return {
        "td3_1_nominal": s1_mod.stage1_jobs(
            cfg, paths, backend="nominal", prefix="td3_1_nominal", out_dir=out, seeds=ab.nominal_seeds
        ),
        "td3_1_literal": s1_mod.stage1_jobs(
            cfg, paths, prefix="td3_1_literal", out_dir=out, seeds=ab.literal_seeds, reward=literal
        ),
        "gptd3_no_action": s2_mod.stage2_jobs(
            cfg,
            paths,
            mode="compensation_no_action",
            prefix="td3_2_noact",
            out_dir=out,
            with_baselines=False,
            seeds=ab.no_action_seeds,
        ),
    }


# --------------------------------------------------------------------------------------------------
# Generalisation (parallel over start poses)
# --------------------------------------------------------------------------------------------------


def grid_starts(cfg: Config) -> list[tuple[float, float, float]]:
    """The start-pose grid: n x n positions, each with every listed heading."""
    g = cfg.evaluate.grid
    xs = np.linspace(*g.x_m, g.n)
    ys = np.linspace(*g.y_m, g.n)
    return [(float(x), float(y), float(h)) for y in ys for x in xs for h in g.headings_rad]


_WORKER_CACHE: dict = {}


def _worker_setup(cfg: Config, gp_path: str, model_paths: tuple[tuple[str, str], ...]):
    """GP predictor and controllers, loaded once per worker process (tasks of one stage share them)."""
    key = (gp_path, model_paths)
    if key not in _WORKER_CACHE:
        import torch

        torch.set_num_threads(1)
        predictor = gp_mod.FastGPPredictor(gp_mod.load_models(gp_path))
        ctrls = s1_mod.controllers(cfg, {name: load_model(p) for name, p in model_paths})
        _WORKER_CACHE[key] = (predictor, ctrls)
    return _WORKER_CACHE[key]


def _grid_task(cfg: Config, gp_path: str, model_paths: tuple, path_name: str, start: tuple) -> list[dict]:
    predictor, ctrls = _worker_setup(cfg, gp_path, model_paths)
    rows = s1_mod.evaluate(cfg, ctrls, predictor, starts=[start], backends=("gp",), path=path_name)
    for r in rows:
        r.pop("trace")
        r["path"] = path_name
        r["start"] = list(start)
    return rows


def pmap_tasks(fn, tasks: Sequence[tuple], workers: int, desc: str = "evaluating") -> list:
    """Run ``fn(*task)`` for every task on ``workers`` processes (spawn), with a progress bar; results in
    task order."""
    workers = max(1, min(workers, os.cpu_count() or 1, len(tasks)))
    bar = tqdm(total=len(tasks), desc=desc, unit="task", file=sys.stderr, mininterval=5.0)
    try:
        if workers == 1:
            out = []
            for t in tasks:
                out.append(fn(*t))
                bar.update()
            return out
        import multiprocessing as mp

        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            out = []
            for res in pool.map(fn, *zip(*tasks, strict=True), chunksize=max(1, len(tasks) // (8 * workers))):
                out.append(res)
                bar.update()
            return out
    finally:
        bar.close()


def generalisation(cfg: Config, paths: Paths, model_paths: dict[str, str]) -> tuple[dict, list[dict]]:
    """Settled fraction and median settling step per path and controller over the start grid."""
    starts = grid_starts(cfg)
    tasks = [(cfg, str(paths.gp_models), tuple(model_paths.items()), p, s) for p in cfg.evaluate.paths for s in starts]
    chunks = pmap_tasks(_grid_task, tasks, cfg.evaluate.workers, desc="start grid")
    rows = [r for chunk in chunks for r in chunk]
    out: dict = {}
    g = cfg.evaluate.grid
    for path_name in cfg.evaluate.paths:
        for fam in ("pid", "kanayama", "td3_1"):
            sel = [r for r in rows if r["path"] == path_name and s1_mod.controller_family(r["controller"]) == fam]
            steps = [r["settling_step"] for r in sel]
            settled = [s for s in steps if s is not None]
            cells = np.zeros((g.n, g.n))
            for iy, y in enumerate(np.linspace(*g.y_m, g.n)):
                for ix, x in enumerate(np.linspace(*g.x_m, g.n)):
                    here = [
                        r["settling_step"] is not None
                        for r in sel
                        if np.isclose(r["start"][0], x) and np.isclose(r["start"][1], y)
                    ]
                    cells[iy, ix] = float(np.mean(here))
            out.setdefault(path_name, {})[fam] = {
                "settled_fraction": float(np.mean([s is not None for s in steps])),
                "settling_step_median": float(np.median(settled)) if settled else None,
                "n_runs": len(steps),
                "grid_settled_fraction": cells.round(4).tolist(),
            }
    meta = {
        "x_m": list(g.x_m),
        "y_m": list(g.y_m),
        "n": g.n,
        "headings_rad": list(g.headings_rad),
        "n_starts": len(starts),
    }
    return {"grid": meta, "paths": out}, rows


# --------------------------------------------------------------------------------------------------
# Robustness on the true plant
# --------------------------------------------------------------------------------------------------


def conditions(cfg: Config) -> list[tuple[str, str, dict]]:
    """(sweep, label, TruePlant overrides) for every robustness condition."""
    rb = cfg.evaluate.robustness
    out = [("noise", f"{f:g}", {"speed_noise_frac": f}) for f in rb.noise_fracs]
    out += [("gain", f"{g:g}", {"gain_scale": g}) for g in rb.gain_scales]
    out += [
        ("mismatch", "swapped", {"mismatch": True}),
        (
            "hardest",
            "hardest",
            {"speed_noise_frac": rb.hardest_noise_frac, "gain_scale": rb.hardest_gain_scale, "mismatch": True},
        ),
    ]
    return out


def _plant_kw(cfg: Config, over: dict, names: Sequence[str]) -> dict:
    kw = {k: v for k, v in over.items() if k != "mismatch"}
    if over.get("mismatch"):
        kw["actuators_of"] = [cfg.evaluate.robustness.mismatch[n] for n in names]
    return kw


def _robustness1_task(cfg: Config, gp_path: str, model_paths: tuple, sweep: str, label: str, over: dict) -> tuple:
    predictor, ctrls = _worker_setup(cfg, gp_path, model_paths)
    robot = cfg.stage1.eval_robot
    rows = s1_mod.evaluate(cfg, ctrls, predictor, backends=("plant",), plant_kw=_plant_kw(cfg, over, [robot]))
    summ = s1_mod.summarise(rows)
    keys = ("settled_fraction", "settling_step_median", "iae_median", "final_error_median")
    entry = {fam: {start: {k: d["plant"][k] for k in keys} for start, d in per.items()} for fam, per in summ.items()}
    return sweep, label, entry, rows if sweep == "hardest" else []


def _sweep(fn, tasks: list[tuple], workers: int, desc: str) -> tuple[dict, list[dict]]:
    """Run robustness tasks ``fn(*task) -> (sweep, label, entry, hardest_rows)`` in parallel; returns
    ``{sweep: {label: entry}}`` and the episodes of the hardest case."""
    out: dict = {}
    hardest_rows: list = []
    for sweep, label, entry, rows in pmap_tasks(fn, tasks, workers, desc=desc):
        out.setdefault(sweep, {})[label] = entry
        hardest_rows += rows
    return out, hardest_rows


def robustness_stage1(cfg: Config, paths: Paths, model_paths: dict[str, str]) -> tuple[dict, list[dict]]:
    """Stage-1 controllers from both starts on the plant under every condition (parallel over conditions);
    also returns the hardest case's episodes."""
    tasks = [(cfg, str(paths.gp_models), tuple(model_paths.items()), *c) for c in conditions(cfg)]
    return _sweep(_robustness1_task, tasks, cfg.evaluate.workers, "stage-1 robustness")


def _robustness2_task(cfg: Config, root: str, runs: dict, sweep: str, label: str, over: dict) -> tuple:
    import torch

    torch.set_num_threads(1)
    names = list(cfg.formation.slots_m)
    hardest = sweep == "hardest"
    rows = s2_mod.evaluate(
        cfg, Paths(root), runs, backends=("plant",), plant_kw=_plant_kw(cfg, over, names), keep_traces=hardest
    )
    summ = s2_mod.summarise(rows, cfg)
    keys = ("total_reward_median", "mean_e_d", "mean_e_c", "final_e_d")
    entry = {m: {k: summ[m]["plant"][k] for k in keys} for m in runs if m in summ}
    if "plant" in summ["improvement"]:
        imp = summ["improvement"]["plant"]
        entry["improvement"] = {
            k: imp[k]
            for k in (
                "e_c_reduction_pct_median",
                "e_c_reduction_pct_ci95",
                "total_reward_delta_median",
                "total_reward_delta_ci95",
            )
        }
    return sweep, label, entry, rows if hardest else []


def robustness_stage2(cfg: Config, paths: Paths, runs: dict) -> tuple[dict, list[dict]]:
    """Formation methods on the plant under every condition; also returns the hardest case's episodes."""
    tasks = [(cfg, str(paths.root), runs, *c) for c in conditions(cfg)]
    return _sweep(_robustness2_task, tasks, cfg.evaluate.workers, "stage-2 robustness")


# --------------------------------------------------------------------------------------------------
# The stage
# --------------------------------------------------------------------------------------------------


def stage_timings(paths: Paths, own_seconds: float) -> dict:
    """Wall time of each stage as recorded in its metrics file (the stage's work, without kernel start)."""
    t = {
        "synthesize": read_json(paths.metric("data"))["wall_seconds"],
        "fit_gp": read_json(paths.metric("gp"))["wall_seconds"],
        "train_stage1": read_json(paths.metric("stage1"))["wall_seconds"],
        "train_stage2": read_json(paths.metric("stage2"))["wall_seconds"],
        "evaluate": round(own_seconds, 1),
    }
    t = {k: float(v) for k, v in t.items()}
    t["total"] = round(sum(t.values()), 1)
    t["total_minutes"] = round(t["total"] / 60, 1)
    return t


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train the ablations, run every evaluation, write evaluate.json, the report and the recording."""
    t0 = time.perf_counter()
    ev = cfg.evaluate
    gp_json, s1_json, s2_json = (read_json(paths.metric(n)) for n in ("gp", "stage1", "stage2"))
    jobs = ablation_jobs(cfg, paths)
    train_summary = run_jobs([j for js in jobs.values() for j in js], ev.workers, desc="ablations")
    save_resolved(cfg, paths.ablation_dir / "config.json")

    predictor = gp_mod.FastGPPredictor(gp_mod.load_models(paths.gp_models))
    main_paths = {f"td3_1_s{s}": str(paths.stage1_dir / f"td3_1_s{s}.zip") for s in cfg.stage1.seeds}

    # reward readings and the value of the GP model (stage-1 ablations), both starts, both backends
    abl_models = {j.name: load_model(j.model_path) for key in ("td3_1_nominal", "td3_1_literal") for j in jobs[key]}
    abl_rows = s1_mod.evaluate(
        cfg, {n: c for n, c in s1_mod.controllers(cfg, abl_models).items() if n in abl_models}, predictor
    )
    abl_summary = s1_mod.summarise(abl_rows)
    stage1_ablations = {"td3_1": {k: s1_json["td3_1"][k] for k in ("origin", "untrained")}, **abl_summary}

    # the residual-policy question: TD3_2 with vs without the TD3_1 action in its input
    runs = s2_mod.method_runs(cfg, paths)
    noact = [
        (j.name, "compensation_no_action", str(s2_mod.td3_1_path(paths, j.seed)), j.seed, str(j.model_path))
        for j in jobs["gptd3_no_action"]
    ]
    res_rows = s2_mod.evaluate(
        cfg,
        paths,
        {"td3_1": [r for r in runs["td3_1"] if r[3] in ev.ablations.no_action_seeds], "gptd3_no_action": noact},
        keep_traces=False,
    )
    per_run = s2_mod.runs_of(res_rows)
    residual = {
        "with_action": s2_json["improvement"],
        "without_action": {b: s2_mod.improvement_over(per_run, "gptd3_no_action", b) for b in s2_mod.BACKENDS},
    }

    gen, gen_rows = generalisation(cfg, paths, main_paths)
    rob1, hardest_rows1 = robustness_stage1(cfg, paths, main_paths)
    rob_runs = {m: runs[m] for m in ("td3_1", "gptd3", "classical")}
    rob2, hardest_rows2 = robustness_stage2(cfg, paths, rob_runs)

    metrics = {
        "profile": cfg.profile,
        "k_e": cfg.stage1.reward.k_e,
        "seeds": {
            "stage1": list(cfg.stage1.seeds),
            "stage2": list(cfg.stage2.seeds),
            "baselines": list(cfg.stage2.baseline_seeds),
            "ablations": dataclasses.asdict(ev.ablations),
        },
        "ablation_training": train_summary,
        "stage1_ablations": stage1_ablations,
        "residual": residual,
        "generalisation": gen,
        "robustness": {
            "stage1": rob1,
            "stage2": rob2,
            "conditions": {
                "noise_fracs": list(ev.robustness.noise_fracs),
                "gain_scales": list(ev.robustness.gain_scales),
                "mismatch": dict(ev.robustness.mismatch),
                "hardest": {
                    "noise_frac": ev.robustness.hardest_noise_frac,
                    "gain_scale": ev.robustness.hardest_gain_scale,
                    "mismatch": True,
                },
            },
        },
    }
    metrics["claims"] = report.claims(gp_json, s1_json, s2_json, metrics, cfg)

    figures = {
        "evaluate_generalisation": figs.plot_generalisation(
            gen, {p: leader_trajectory(cfg.scenario, p).pos for p in ev.paths}
        ),
        "evaluate_robustness": figs.plot_robustness(metrics["robustness"]),
        "evaluate_gp_value": figs.plot_gp_value(stage1_ablations),
    }
    for name, fig in figures.items():
        save_figure(fig, paths.figure(name))
    record_hardest(cfg, hardest_rows1, hardest_rows2, paths.recordings / "evaluate.rrd")
    metrics["timings"] = stage_timings(paths, time.perf_counter() - t0)
    write_json(paths.metric("evaluate"), metrics)
    write_json(paths.metric("timings"), metrics["timings"])
    for target, text in (
        (paths.reports / "REPORT.md", report.render_report(metrics, gp_json, s1_json, s2_json)),
        (paths.reports / "results.md", report.render_results(metrics)),
    ):
        with atomic_path(target) as tmp:
            tmp.write_text(text)
    tables = {"claims": report.claims_frame(metrics["claims"])}
    return StageResult(metrics, tables, figures, metrics["timings"]["evaluate"])


def record_hardest(cfg: Config, tracking_rows: list[dict], formation_rows: list[dict], path: Path) -> None:
    """The hardest robustness case, stage 1 (both starts) and stage 2 (every method), in one recording.

    ``tracking_rows`` / ``formation_rows``: the episodes (with traces) the robustness sweeps ran for it.
    """
    from gptd3.recording import RECORD_STRIDE_DEFAULT, Recording, color_of
    from gptd3.scenario import stage1_target

    leader = stage1_target(cfg)
    k = np.arange(0, leader.steps + 1, RECORD_STRIDE_DEFAULT)
    names = list(cfg.formation.slots_m)
    views = []
    with Recording(path, "evaluate-hardest") as rec:
        rec.path_strip("world/leader/path", leader.pos, color_of("leader"))
        rec.trajectory("world/leader", k, leader.pose[k], color_of("leader"), label="leader")
        for r in tracking_rows:
            if r["episode"]:
                continue
            run = f"stage1/{r['start']}"
            rec.trajectory(
                f"world/{run}/{r['controller']}",
                k,
                r["trace"]["pose"][k],
                color_of(r["controller"]),
                label=r["controller"],
            )
            rec.scalars(
                f"metrics/stage1_error/{r['start']}/{r['controller']}",
                k,
                r["trace"]["e_d"][k],
                color_of(r["controller"]),
                name=f"{r['controller']} from {r['start']}",
            )
        views += [
            (f"stage 1 from {s} (hardest plant)", ["world/leader/**", f"world/stage1/{s}/**"])
            for s in ("origin", "untrained")
        ]
        shown = set()
        for r in formation_rows:
            if r["episode"] or r["method"] in shown:
                continue
            shown.add(r["method"])
            tr = r["trace"]
            for i, a in enumerate(names):
                rec.trajectory(f"world/stage2/{r['method']}/{a}", k, tr["pose"][k, i], color_of(a), label=a)
                rec.scalars(
                    f"metrics/stage2_e_c/{r['method']}/{a}", k, tr["e_c"][k, i], color_of(a), name=f"{a} {r['method']}"
                )
            views.append(
                (f"stage 2 {r['method']} (hardest plant)", ["world/leader/**", f"world/stage2/{r['method']}/**"])
            )
        rec.blueprint(
            views,
            [
                ("stage-1 position error (m)", "metrics/stage1_error"),
                ("stage-2 follower-centric error (m)", "metrics/stage2_e_c"),
            ],
        )
