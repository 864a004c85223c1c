"""Stage 06 ``adapt``: a robot that changed in service, new samples, a refitted GP and a fine-tuned TD3_1.

For each changed robot of ``adapt.changes`` (on ``stage1.eval_robot``) and each budget N of new samples
(``adapt.new_samples``):

1. collect the samples on the changed robot, refit its GP warm and keep the better of the two refits on
   a held-out grid of the changed robot (:mod:`gptd3.adapt`); N = 0 keeps the old GP;
2. where ``adapt.finetune_at`` asks for it, fine-tune every TD3_1 seed from its trained weights in the
   refitted GP, for each budget M of ``adapt.finetune_steps`` (one run per seed, saved at every budget on
   the way);
3. evaluate on the changed robot, on the true plant, from both test starts and along each of
   ``adapt.paths`` from the origin, with dwell settling: the un-adapted TD3_1, the adapted TD3_1 of every
   M (where fine-tuned), Kanayama (no model) and GP-MPPI on the refitted GP (it adapts the moment the GP
   does).

Writes ``models/adapt/<change>/`` (the refitted GPs and fine-tuned models) and returns the metrics of
``reports/metrics/adapt.json``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pandas as pd

from gptd3 import adapt
from gptd3 import gp as gp_mod
from gptd3.config import Config, PlantChange
from gptd3.control import Kanayama, PolicyController
from gptd3.envs.tracking import make_tracking_env
from gptd3.evaluation import tracking
from gptd3.evaluation.metrics import bootstrap_ci, median_or_none
from gptd3.evaluation.parallel import one_thread, pmap
from gptd3.figures.adapt import plot_data_efficiency
from gptd3.io import read_json, write_json
from gptd3.mppi import GPMPPI
from gptd3.paths import Paths
from gptd3.plant import NO_CHANGE
from gptd3.rl.jobs import DYNAMICS_BACKENDS, selected_dynamics, tracking_jobs
from gptd3.rl.train import load_model
from gptd3.stages.common import StageResult, save_figures


def adapt_dir(paths: Paths, label: str) -> Path:
    return paths.root / "models" / "adapt" / label


def gp_path(paths: Paths, label: str, n: int) -> Path:
    """The robot's GP after N new samples (N = 0: the stage-02 GPs)."""
    return paths.gp_models if n == 0 else adapt_dir(paths, label) / f"gp_n{n}.pt"


def model_path(paths: Paths, label: str, n: int, m: int, seed: int) -> Path:
    return adapt_dir(paths, label) / f"td3_1_s{seed}_n{n}_m{m}.zip"


def prepare(cfg: Config, root: str, label: str, change: PlantChange) -> dict:
    """Collect, refit and choose for every N of one change; saves the GPs; returns its ``gp`` metrics."""
    one_thread()
    paths = Paths(root)
    robot = cfg.stage1.eval_robot
    old = gp_mod.load_models(paths.gp_models)[robot]
    samples = pd.read_csv(paths.root / "data" / "samples.csv")
    old_rows = samples[samples["robot"] == robot]
    new = adapt.collect(cfg, label, change)
    test = adapt.heldout(cfg, change)
    out = {"old": adapt.heldout_error(old, test), "budgets": {}}
    for n in cfg.adapt.new_samples:
        if n == 0:
            continue
        t0 = time.perf_counter()
        candidates = adapt.refit_candidates(cfg, old, old_rows, new.head(n))
        seconds = time.perf_counter() - t0  # both candidates
        chosen, errors = adapt.choose(candidates, test)
        gp_mod.save_models({robot: candidates[chosen]}, gp_path(paths, label, n))
        out["budgets"][str(n)] = {"chosen": chosen, "errors": errors, "refit_seconds": round(seconds, 2)}
    return out


def finetune_task(cfg: Config, root: str, label: str, n: int, seed: int) -> dict:
    """Fine-tune TD3_1 of ``seed`` in the GP after N samples, saving it at every M; returns the wall times."""
    one_thread()
    paths = Paths(root)
    robot = cfg.stage1.eval_robot
    backend = DYNAMICS_BACKENDS.get(selected_dynamics(cfg, paths), "gp")
    env = make_tracking_env(cfg, str(gp_path(paths, label, n)), backend, (robot,))
    job = next(j for j in tracking_jobs(cfg, paths) if j.seed == seed)
    model = load_model(job.model_path)
    done, seconds = 0, {}
    t0 = time.perf_counter()
    for m in cfg.adapt.finetune_steps:
        if m == 0:
            continue
        model = adapt.finetune(model, env, m - done, cfg, seed=seed + 1000 * m)
        done = m
        seconds[str(m)] = round(time.perf_counter() - t0, 1)
        model.save(model_path(paths, label, n, m, seed))
    return {"label": label, "n": n, "seed": seed, "seconds": seconds}


def finetuned(cfg: Config, label: str, n: int) -> bool:
    """Whether TD3_1 is fine-tuned for change ``label`` after N new samples (``adapt.finetune_at``)."""
    return n in cfg.adapt.finetune_at.get(label, ())


def _conditions(cfg: Config) -> list[tuple[str, str | tuple, str | None]]:
    """(name, start, path): both test starts on ``scenario.path``, and each ``adapt.paths`` from the origin."""
    return [(s, s, None) for s in tracking.STARTS] + [(p, "origin", p) for p in cfg.adapt.paths]


RECORDED = "motor_one_0.7"
"""The change whose adaptation goes into the recording (if it is in ``adapt.changes``; else the first)."""


def recorded_change(cfg: Config) -> str:
    return RECORDED if RECORDED in cfg.adapt.changes else next(iter(cfg.adapt.changes))


def evaluate_task(cfg: Config, root: str, label: str, change: PlantChange, n: int) -> list[dict]:
    """Every compared controller on the changed robot after N samples (plant, dwell settling); the rows of
    the recorded change from the origin keep their traces."""
    one_thread()
    paths = Paths(root)
    predictor = gp_mod.FastGPPredictor(gp_mod.load_models(gp_path(paths, label, n)))
    seeds = list(cfg.stage1.seeds)
    ctrls: dict[str, dict] = {"mppi": {"mppi": GPMPPI(cfg, predictor)}}
    if n == 0:  # the controllers that do not change with N: once per change
        ctrls["td3_1"] = {j.name: PolicyController(load_model(j.model_path), j.name) for j in tracking_jobs(cfg, paths)}
        ctrls["kanayama"] = {"kanayama": Kanayama.from_config(cfg)}
    elif finetuned(cfg, label, n):
        for m in cfg.adapt.finetune_steps:
            if m:
                ctrls[f"td3_1_m{m}"] = {
                    f"td3_1_s{s}": PolicyController(load_model(model_path(paths, label, n, m, s)), f"td3_1_s{s}")
                    for s in seeds
                }
    rows = []
    for name, start, path in _conditions(cfg):
        keep = label == recorded_change(cfg) and name == "origin"
        for r in tracking.evaluate(
            cfg,
            ctrls,
            predictor,
            starts=[start],
            backends=("plant",),
            path=path,
            change=change,
            keep_traces=keep,
            noise_runs=cfg.adapt.eval_episodes,
        ):
            rows.append({**r, "change": label, "n": n, "condition": name})
    return rows


def record_adaptation(cfg: Config, rows: list[dict], path: Path) -> None:
    """The recorded change's first TD3_1 seed from the origin on the true plant, one tab per N: un-adapted
    (N = 0) and after the largest fine-tuning budget (N > 0), each with Kanayama and MPPI beside it."""
    from gptd3.recording import Recording, tracking_layout

    label = recorded_change(cfg)
    seed0 = f"td3_1_s{cfg.stage1.seeds[0]}"
    m_max = f"td3_1_m{max(cfg.adapt.finetune_steps)}"
    shown = []
    for r in rows:
        if r["change"] != label or r["condition"] != "origin" or r["episode"] != 0 or r["trace"] is None:
            continue
        if r["family"].startswith("td3_1") and (r["controller"] != seed0 or r["family"] not in ("td3_1", m_max)):
            continue
        adapted = r["family"].startswith("td3_1_m")
        name = f"{r['controller']}_{r['family'].split('_')[-1]}" if adapted else r["controller"]
        shown.append({**r, "controller": name, "backend": f"n{r['n']}"})  # e.g. "td3_1_s0_m5000" in tab "N = 100"
    # the N-independent controllers (un-adapted TD3_1, Kanayama) beside every N
    fixed = [r for r in shown if r["n"] == 0 and r["family"] != "mppi"]
    for n in cfg.adapt.new_samples[1:]:
        shown += [{**r, "backend": f"n{n}"} for r in fixed]
    with Recording(path, "adapt") as rec:
        tracking_layout(rec, shown, cfg, titles={f"n{n}": f"N = {n}" for n in cfg.adapt.new_samples})


def summarise(cfg: Config, rows: list[dict]) -> dict:
    """``{change: {family: {N: {condition | "all": summary}}}}``: settled fraction (with a bootstrap
    interval over the runs' seeds), median settling step and the number of runs; "all" pools the
    conditions. The families that do not change with N appear under N = 0 only."""
    groups: dict = {}
    for r in rows:
        per_n = groups.setdefault(r["change"], {}).setdefault(r["family"], {}).setdefault(str(r["n"]), {})
        per_n.setdefault(r["condition"], []).append(r)
        per_n.setdefault("all", []).append(r)

    def summary(rs: list[dict]) -> dict:
        steps = [r["settling_step"] for r in rs]
        by_run: dict = {}
        for r in rs:
            by_run.setdefault(r["controller"], []).append(r["settling_step"] is not None)
        per_run = [float(np.mean(v)) for v in by_run.values()]
        return {
            "settled_fraction": float(np.mean([s is not None for s in steps])),
            "settled_fraction_ci95": bootstrap_ci(per_run, np.mean),
            "settling_step_median": median_or_none(steps),
            "n_runs": len(steps),
        }

    return {
        c: {
            f: {n: {k: summary(rs) for k, rs in per_k.items()} for n, per_k in per_n.items()}
            for f, per_n in per_f.items()
        }
        for c, per_f in groups.items()
    }


def run(cfg: Config, paths: Paths) -> StageResult:
    """The whole adaptation grid; writes ``reports/metrics/adapt.json`` and the data-efficiency figure."""
    t0 = time.perf_counter()
    ad = cfg.adapt
    paths.require(paths.gp_models, "fit_gp", "GP models")
    for label in ad.changes:
        adapt_dir(paths, label).mkdir(parents=True, exist_ok=True)
    root = str(paths.root)
    gps = pmap(prepare, [(cfg, root, lb, ch) for lb, ch in ad.changes.items()], ad.workers, desc="refit GPs")
    tasks = [(cfg, root, lb, n, s) for lb, ns in ad.finetune_at.items() for n in ns for s in cfg.stage1.seeds]
    tuned = pmap(finetune_task, tasks, ad.workers, desc="fine-tune TD3_1")
    ev = [(cfg, root, lb, ch, n) for lb, ch in ad.changes.items() for n in ad.new_samples]
    rows = [r for chunk in pmap(evaluate_task, ev, ad.workers, desc="evaluate on the changed robots") for r in chunk]
    record_adaptation(cfg, rows, paths.recordings / "adapt.rrd")
    stage1 = read_json(paths.metric("stage1"))
    old = gp_mod.load_models(paths.gp_models)[cfg.stage1.eval_robot]
    metrics = {
        "profile": cfg.profile,
        "robot": cfg.stage1.eval_robot,
        "seeds": list(cfg.stage1.seeds),
        "changes": {lb: ch.model_dump(mode="json") for lb, ch in ad.changes.items()},
        "new_samples": list(ad.new_samples),
        "finetune_steps": list(ad.finetune_steps),
        "finetune_at": {lb: list(ns) for lb, ns in ad.finetune_at.items()},
        "eval_episodes": ad.eval_episodes,
        "gp": dict(zip(ad.changes, gps, strict=True)),
        # the floor a refit can reach: the stage-02 GP on the same held-out grid of the unchanged robot
        "gp_unchanged": adapt.heldout_error(old, adapt.heldout(cfg, NO_CHANGE)),
        "finetune_seconds": tuned,
        "controllers": summarise(cfg, rows),
        "unchanged_td3_1": {s: stage1["td3_1"][s]["plant"]["settling_step_median"] for s in tracking.STARTS},
        "wall_seconds": round(time.perf_counter() - t0, 1),
    }
    figures = {"adapt_data_efficiency": plot_data_efficiency(metrics)}
    save_figures(figures, paths)
    write_json(paths.metric("adapt"), metrics)
    return StageResult(metrics, {}, figures, metrics["wall_seconds"])
