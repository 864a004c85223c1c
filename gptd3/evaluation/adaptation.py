"""Stage 06's evaluation: the controllers on a changed robot after N new samples, summaries over the grid
of changes and budgets, and the recording of one adaptation.

The grid itself (collect, refit, fine-tune) is run by :mod:`gptd3.stages.adapt`; the algorithm is in
:mod:`gptd3.evaluation.adapt`. Files: :meth:`gptd3.core.paths.Paths.adapt_gp` and
:meth:`~gptd3.core.paths.Paths.adapt_model`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gptd3.agents import parts
from gptd3.agents.jobs import tracking_jobs
from gptd3.agents.trackers import PolicyController
from gptd3.core.config import Config, PlantChange
from gptd3.core.paths import Paths
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.metrics import bootstrap_ci, median_or_none, settled_fraction
from gptd3.evaluation.parallel import one_thread
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.saved import load_model
from gptd3.robot.scenario import STARTS
from gptd3.viz.layouts import tracking_layout
from gptd3.viz.recording import Recording


def finetuned(cfg: Config, label: str, n: int) -> bool:
    """Whether TD3_1 is fine-tuned for change ``label`` after N new samples (``adapt.finetune_at``)."""
    return n in cfg.adapt.finetune_at.get(label, ())


def _conditions(cfg: Config) -> list[tuple[str, str | tuple, str | None]]:
    """(name, start, path): both test starts on ``scenario.path``, and each ``adapt.paths`` from the origin."""
    return [(s, s, None) for s in STARTS] + [(p, "origin", p) for p in cfg.adapt.paths]


RECORDED = "motor_one_0.7"
"""The change whose adaptation goes into the recording (if it is in ``adapt.changes``; else the first)."""


def recorded_change(cfg: Config) -> str:
    return RECORDED if RECORDED in cfg.adapt.changes else next(iter(cfg.adapt.changes))


def evaluate_task(cfg: Config, root: str, label: str, change: PlantChange, n: int) -> list[dict]:
    """Every compared controller on the changed robot after N samples (plant, dwell settling); the rows of
    the recorded change from the origin keep their traces."""
    one_thread()
    paths = Paths(root)
    predictor = FastGPPredictor(gp_mod.load_models(paths.adapt_gp(label, n)))
    seeds = list(cfg.stage1.seeds)
    ctrls: dict[str, dict] = {"mppi": {"mppi": parts.mppi(cfg, predictor)}}
    if n == 0:  # the controllers that do not change with N: once per change
        ctrls["td3_1"] = {j.name: PolicyController(load_model(j.model_path), j.name) for j in tracking_jobs(cfg, paths)}
        ctrls["kanayama"] = {"kanayama": parts.kanayama(cfg)}
    elif finetuned(cfg, label, n):
        for m in cfg.adapt.finetune_steps:
            if m:
                ctrls[f"td3_1_m{m}"] = {
                    f"td3_1_s{s}": PolicyController(load_model(paths.adapt_model(label, n, m, s)), f"td3_1_s{s}")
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
        tracking_layout(rec, shown, cfg.scenario, titles={f"n{n}": f"N = {n}" for n in cfg.adapt.new_samples})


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
            "settled_fraction": settled_fraction(steps),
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
