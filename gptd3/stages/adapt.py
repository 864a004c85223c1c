"""Stage 06 ``adapt``: a robot that changed in service, new samples, a refitted GP and a fine-tuned TD3_1.

For each changed robot of ``adapt.changes`` (on ``stage1.eval_robot``) and each budget N of new samples
(``adapt.new_samples``):

1. collect the samples on the changed robot, refit its GP warm and keep the better of the two refits on
   a held-out grid of the changed robot (:mod:`gptd3.evaluation.adapt`); N = 0 keeps the old GP;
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

import functools
import time

from gptd3.agents import parts
from gptd3.agents.jobs import DYNAMICS_BACKENDS, selected_dynamics, tracking_jobs
from gptd3.core.config import Config, PlantChange
from gptd3.core.paths import Paths
from gptd3.evaluation import adapt, adaptation
from gptd3.evaluation.parallel import one_thread, pmap, shared_pools
from gptd3.models import gp as gp_mod
from gptd3.rl.batched import even_parts
from gptd3.rl.saved import load_model
from gptd3.robot.plant import NO_CHANGE
from gptd3.robot.scenario import STARTS
from gptd3.stages.common import StageResult, read_samples, save_figures, write_metrics
from gptd3.viz.figures.adapt import plot_data_efficiency


def prepare(cfg: Config, root: str, label: str, change: PlantChange) -> dict:
    """Collect, refit and choose for every N of one change; saves the GPs; returns its ``gp`` metrics."""
    one_thread()
    paths = Paths(root)
    robot = cfg.stage1.eval_robot
    old = gp_mod.load_models(paths.gp_models, [robot])[robot]
    samples = read_samples(cfg, paths, [robot])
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
        gp_mod.save_models({robot: candidates[chosen]}, paths.adapt_gp(label, n))
        out["budgets"][str(n)] = {"chosen": chosen, "errors": errors, "refit_seconds": round(seconds, 2)}
    return out


def finetune_task(cfg: Config, root: str, label: str, n: int, seeds: list[int]) -> list[dict]:
    """Fine-tune the TD3_1 of ``seeds`` (one seed batch) in the GP after N samples, saving each at every M;
    returns each seed's wall times."""
    one_thread()
    paths = Paths(root)
    robot = cfg.stage1.eval_robot
    backend = DYNAMICS_BACKENDS.get(selected_dynamics(cfg, paths), "gp")
    make_env = functools.partial(parts.make_env, cfg, str(paths.adapt_gp(label, n)), backend, (robot,))
    trained = {j.seed: j for j in tracking_jobs(cfg, paths)}
    models = [load_model(trained[s].model_path) for s in seeds]
    budgets = [m for m in cfg.adapt.finetune_steps if m > 0]
    seconds: dict[str, float] = {}
    t0 = time.perf_counter()
    for m, tuned in adapt.finetune(models, make_env, budgets, cfg, [s + 1000 for s in seeds]):
        seconds[str(m)] = round(time.perf_counter() - t0, 1)
        for s, model in zip(seeds, tuned, strict=True):
            model.save(paths.adapt_model(label, n, m, s))
    return [{"label": label, "n": n, "seed": s, "seconds": seconds, "batch": len(seeds)} for s in seeds]


@shared_pools()  # its sweeps share one set of worker processes
def run(cfg: Config, paths: Paths) -> StageResult:
    """The whole adaptation grid; writes ``reports/metrics/adapt.json`` and the data-efficiency figure."""
    t0 = time.perf_counter()
    ad = cfg.adapt
    read_samples(cfg, paths, [cfg.stage1.eval_robot])  # the inputs are checked before anything is written
    gp_mod.load_models(paths.require(paths.gp_models, "fit_gp", "GP models"), [cfg.stage1.eval_robot])
    stage1 = paths.read_metric("stage1")  # stage 03 has run: its TD3_1 models are there
    for label in ad.changes:
        paths.adapt_dir(label).mkdir(parents=True, exist_ok=True)
    root = str(paths.root)
    gps = pmap(prepare, [(cfg, root, lb, ch) for lb, ch in ad.changes.items()], ad.workers, desc="refit GPs")
    sets = even_parts(cfg.stage1.seeds, -(-len(cfg.stage1.seeds) // cfg.rl.batch_seeds))  # fewest batches
    tasks = [(cfg, root, lb, n, ss) for lb, ns in ad.finetune_at.items() for n in ns for ss in sets]
    tuned = [r for chunk in pmap(finetune_task, tasks, ad.workers, desc="fine-tune TD3_1") for r in chunk]
    ev = [(cfg, root, lb, ch, n) for lb, ch in ad.changes.items() for n in ad.new_samples]
    rows = [
        r
        for chunk in pmap(adaptation.evaluate_task, ev, ad.workers, desc="evaluate on the changed robots")
        for r in chunk
    ]
    adaptation.record_adaptation(cfg, rows, paths.recordings / "adapt.rrd")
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
        # a reference: the stage-02 GP on the same held-out grid driven on the unchanged robot
        "gp_unchanged": adapt.heldout_error(old, adapt.heldout(cfg, NO_CHANGE)),
        "finetune_seconds": tuned,
        "controllers": adaptation.summarise(cfg, rows),
        "unchanged_td3_1": {s: stage1["td3_1"][s]["plant"]["settling_step_median"] for s in STARTS},
        "wall_seconds": round(time.perf_counter() - t0, 1),
    }
    figures = {"adapt_data_efficiency": plot_data_efficiency(metrics)}
    save_figures(figures, paths)
    write_metrics(paths, "adapt", metrics)
    return StageResult(metrics, {}, figures, metrics["wall_seconds"])
