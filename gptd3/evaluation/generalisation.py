"""Generalisation: every compared stage-1 controller from a grid of start poses around each leader path
(GP backend, and the true plant for ``evaluate.grid.plant_paths``), in parallel over (path, backend, block
of starts) tasks, each block one batch of episodes per controller; and every compared controller on the
validation scenarios that chose TD3_1's training dynamics (the training distribution, with randomised
actuators)."""

from __future__ import annotations

import numpy as np

from gptd3 import gp as gp_mod
from gptd3.config import Config
from gptd3.control import build_controllers
from gptd3.evaluation import tracking
from gptd3.evaluation.metrics import median_or_none, settled_fraction, settling_step
from gptd3.evaluation.parallel import pmap, worker_cached
from gptd3.evaluation.selection import SELECTION_SEED, validation_env
from gptd3.paths import Paths


def grid_starts(cfg: Config) -> list[tuple[float, float, float]]:
    """The start-pose grid: n x n positions, each with every listed heading."""
    g = cfg.evaluate.grid
    xs = np.linspace(*g.x_m, g.n)
    ys = np.linspace(*g.y_m, g.n)
    return [(float(x), float(y), float(h)) for y in ys for x in xs for h in g.headings_rad]


def compared(cfg: Config, root: str) -> tuple[gp_mod.FastGPPredictor, dict]:
    """The GP predictor and the compared controllers (baselines and learned families), once per process."""

    def build():
        paths = Paths(root)
        predictor = gp_mod.FastGPPredictor(gp_mod.load_models(paths.gp_models))
        return predictor, build_controllers(cfg, paths)

    return worker_cached(("compared", root), build)


GRID_BLOCK = 10
"""Start poses per grid task on the GP backend (one batch of episodes per controller)."""

PLANT_BLOCK = 5
"""Start poses per grid task on the true plant (stateful scenes: smaller tasks balance the workers)."""


def _grid_task(cfg: Config, root: str, path_name: str, backend: str, starts: list[tuple]) -> list[dict]:
    predictor, ctrls = compared(cfg, root)
    rows = tracking.evaluate(
        cfg,
        ctrls,
        predictor,
        starts=starts,
        backends=(backend,),
        path=path_name,
        keep_traces=False,
        noise_runs=cfg.evaluate.grid.plant_noise_runs,
    )
    for r in rows:
        r.pop("trace")
        r["path"] = path_name
        r["start"] = list(r["start"])
    return rows


def grid_summary(cfg: Config, rows: list[dict]) -> dict:
    """Per family: settled fraction and median settling over the grid, and the settled fraction of each
    grid cell (over headings, seeds and noise realisations)."""
    g = cfg.evaluate.grid
    xs, ys = np.linspace(*g.x_m, g.n), np.linspace(*g.y_m, g.n)
    out: dict = {}
    for fam in dict.fromkeys(r["family"] for r in rows):
        sel = [r for r in rows if r["family"] == fam]
        steps = [r["settling_step"] for r in sel]
        cells = np.zeros((g.n, g.n))
        for iy, y in enumerate(ys):
            for ix, x in enumerate(xs):
                here = [
                    r["settling_step"] is not None
                    for r in sel
                    if np.isclose(r["start"][0], x) and np.isclose(r["start"][1], y)
                ]
                cells[iy, ix] = float(np.mean(here))
        out[fam] = {
            "settled_fraction": settled_fraction(steps),
            "settling_step_median": median_or_none(steps),
            "n_runs": len(steps),
            "grid_settled_fraction": cells.round(4).tolist(),
        }
    return out


def generalisation(cfg: Config, paths: Paths) -> dict:
    """``evaluate.json``'s ``generalisation`` section: the grid and, per path and family, its summary on the
    GP backend (``paths``) and, for ``evaluate.grid.plant_paths``, on the true plant (``plant``)."""
    starts = grid_starts(cfg)
    ev = cfg.evaluate
    root = str(paths.root)
    tasks = [
        (cfg, root, p, "gp", starts[i : i + GRID_BLOCK]) for p in ev.paths for i in range(0, len(starts), GRID_BLOCK)
    ]
    tasks += [
        (cfg, root, p, "plant", starts[i : i + PLANT_BLOCK])
        for p in ev.grid.plant_paths
        for i in range(0, len(starts), PLANT_BLOCK)
    ]
    tasks.sort(key=lambda t: t[3] != "plant")  # the long plant tasks first, so that no worker idles at the end
    rows = [r for chunk in pmap(_grid_task, tasks, ev.workers, desc="start grid") for r in chunk]
    g = ev.grid
    meta = {
        "x_m": list(g.x_m),
        "y_m": list(g.y_m),
        "n": g.n,
        "headings_rad": list(g.headings_rad),
        "n_starts": len(starts),
    }

    def on(p: str, backend: str) -> dict:
        return grid_summary(cfg, [r for r in rows if r["path"] == p and r["backend"] == backend])

    gp_rows = {p: on(p, "gp") for p in ev.paths}
    plant = {p: on(p, "plant") for p in g.plant_paths}
    return {
        "grid": meta,
        "paths": gp_rows,
        "plant": {"backend": cfg.plant.backend, "noise_runs": g.plant_noise_runs, "paths": plant},
    }


def validation_steps(cfg: Config, predictor: gp_mod.FastGPPredictor, controller) -> list[int | None]:
    """Settling steps (dwell definition; None = never) of one controller on the ``stage1.selection_episodes``
    validation scenarios of :mod:`gptd3.evaluation.selection`, all of them one batch: the same episodes as
    the selection's one-at-a-time :func:`~gptd3.evaluation.selection.validate_policy`."""
    n = cfg.stage1.selection_episodes
    envs = [validation_env(cfg, predictor) for _ in range(n)]
    episodes = tracking.rollout_batch(envs, controller, [SELECTION_SEED + i for i in range(n)])
    sc = cfg.scenario
    return [settling_step(ep.arrays["e_d"], sc.settle_tol_m, sc.settle_dwell_steps) for ep in episodes]


def _validation_task(cfg: Config, root: str, family: str, name: str) -> list[int | None]:
    predictor, ctrls = compared(cfg, root)
    return validation_steps(cfg, predictor, ctrls[family][name])


def validation(cfg: Config, paths: Paths) -> dict:
    """``evaluate.json``'s ``validation`` section: every compared controller (baselines and learned
    families) on the ``stage1.selection_episodes`` validation scenarios of :mod:`gptd3.evaluation.selection`:
    random training starts, random circles and lines, one GP posterior function of a random training robot,
    randomised wheel gains and command delay. The same scenarios scored the training-dynamics variants, so a
    seed of the default TD3_1 scores here what it scored in the selection.

    Returns ``{family: {settled_fraction, settling_step_median, settling_step_median_unsettled_as_never,
    n_runs, per_run: {run: settled fraction}}}``.
    """
    root = str(paths.root)
    _, ctrls = compared(cfg, root)
    runs = [(f, n) for f, by_name in ctrls.items() for n in by_name]
    results = pmap(_validation_task, [(cfg, root, f, n) for f, n in runs], cfg.evaluate.workers, desc="validation")
    never = cfg.scenario.episode_steps + 1
    out: dict = {}
    for fam in ctrls:
        per_run = {n: steps for (f, n), steps in zip(runs, results, strict=True) if f == fam}
        steps = [s for run_steps in per_run.values() for s in run_steps]
        out[fam] = {
            "settled_fraction": settled_fraction(steps),
            "settling_step_median": median_or_none(steps),
            "settling_step_median_unsettled_as_never": float(np.median([never if s is None else s for s in steps])),
            "n_runs": len(steps),
            "per_run": {n: settled_fraction(s) for n, s in per_run.items()},
        }
    return out
