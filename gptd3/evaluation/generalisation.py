"""Generalisation: every compared stage-1 controller from a grid of start poses around each leader path
(GP backend, and the true plant for ``evaluate.grid.plant_paths``), in parallel over (path, backend, block
of starts) tasks, each block one batch of episodes per controller; and every compared controller on the
validation scenarios that chose TD3_1's training dynamics (the training distribution, with randomised
actuators)."""

from __future__ import annotations

import numpy as np

from gptd3.agents.trackers import build_controllers
from gptd3.core.config import Config
from gptd3.core.paths import Paths
from gptd3.evaluation import scores
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.metrics import median_or_none, settled_fraction
from gptd3.evaluation.parallel import built_from, pmap, worker_cached
from gptd3.evaluation.reachability import feasibility, gp_top_speed, outrun, true_top_speed
from gptd3.evaluation.validation import ValidationSet
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.scenario import stage1_target


def grid_starts(cfg: Config) -> list[tuple[float, float, float]]:
    """The start-pose grid: n x n positions, each with every listed heading."""
    g = cfg.evaluate.grid
    xs = np.linspace(*g.x_m, g.n)
    ys = np.linspace(*g.y_m, g.n)
    return [(float(x), float(y), float(h)) for y in ys for x in xs for h in g.headings_rad]


def compared(cfg: Config, root: str) -> tuple[FastGPPredictor, dict]:
    """The GP predictor and the compared controllers (baselines and learned families), once per process."""

    paths = Paths(root)

    def build():
        predictor = FastGPPredictor(gp_mod.load_models(paths.gp_models))
        return predictor, build_controllers(cfg, paths)

    files = [paths.gp_models, *sorted(paths.stage1_dir.glob("**/*.zip"))]
    return worker_cached(("compared", root, built_from(cfg, *files)), build)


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


def grid_summary(cfg: Config, rows: list[dict], feasible: dict[tuple, bool]) -> dict:
    """Per family, over the feasible starts (``feasible``: start -> whether its scenario is feasible,
    :func:`~gptd3.evaluation.reachability.feasibility`): settled fraction and median settling, and the
    settled fraction of each grid cell (over headings, seeds and noise realisations; None where no start
    of the cell is feasible). The infeasible starts are listed apart."""
    g = cfg.evaluate.grid
    xs, ys = np.linspace(*g.x_m, g.n), np.linspace(*g.y_m, g.n)
    out: dict = {}
    for fam in dict.fromkeys(r["family"] for r in rows):
        sel = [r for r in rows if r["family"] == fam and feasible[tuple(r["start"])]]
        steps = [r["settling_step"] for r in sel]
        cells = [[None] * g.n for _ in range(g.n)]
        for iy, y in enumerate(ys):
            for ix, x in enumerate(xs):
                here = [
                    r["settling_step"] is not None
                    for r in sel
                    if np.isclose(r["start"][0], x) and np.isclose(r["start"][1], y)
                ]
                cells[iy][ix] = round(float(np.mean(here)), 4) if here else None
        out[fam] = {
            "settled_fraction": settled_fraction(steps),
            "settling_step_median": median_or_none(steps),
            "n_runs": len(steps),
            "grid_settled_fraction": cells,
        }
    return out


def grid_feasibility(cfg: Config, predictor: FastGPPredictor, path: str, backend: str) -> dict:
    """Every grid start's feasibility on ``path`` for the evaluated robot's top speed on ``backend`` (its GP
    model on ``gp``, the true robot's steady state on the plant): ``{start: feasibility}``."""
    robot = cfg.stage1.eval_robot
    v_max = gp_top_speed(cfg, predictor, robot) if backend == "gp" else true_top_speed(cfg, robot)
    target = stage1_target(cfg.scenario, path)
    b = outrun(target, v_max)["lag_bound_m"]
    return {tuple(s): feasibility(cfg.scenario, target, s, v_max, b) for s in grid_starts(cfg)}


def generalisation(cfg: Config, paths: Paths) -> dict:
    """``evaluate.json``'s ``generalisation`` section: the grid and, per path and family, its summary on the
    GP backend (``paths``) and, for ``evaluate.grid.plant_paths``, on the true plant (``plant``), each over
    the feasible starts; the infeasible starts of each, with why, under ``infeasible[backend][path]``."""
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
    predictor = FastGPPredictor(gp_mod.load_models(paths.gp_models))

    infeasible: dict = {"gp": {}, "plant": {}}

    def on(p: str, backend: str) -> dict:
        feas = grid_feasibility(cfg, predictor, p, backend)
        mine = [r for r in rows if r["path"] == p and r["backend"] == backend]
        infeasible[backend][p] = [{"start": list(s), "why": f["why"]} for s, f in feas.items() if not f["feasible"]]
        return grid_summary(cfg, mine, {s: f["feasible"] for s, f in feas.items()})

    gp_rows = {p: on(p, "gp") for p in ev.paths}
    plant = {p: on(p, "plant") for p in g.plant_paths}
    return {
        "grid": meta,
        "paths": gp_rows,
        "plant": {"backend": cfg.plant.backend, "noise_runs": g.plant_noise_runs, "paths": plant},
        "infeasible": infeasible,
    }


def _validation_set(cfg: Config, root: str) -> ValidationSet:
    predictor, _ = compared(cfg, root)
    key = ("validation", root, built_from(cfg, Paths(root).gp_models))
    return worker_cached(key, lambda: ValidationSet(cfg, predictor))


def _validation_task(cfg: Config, root: str, family: str, name: str) -> list[int | None]:
    _, ctrls = compared(cfg, root)
    return _validation_set(cfg, root).settling_steps(ctrls[family][name])


def validation(cfg: Config, paths: Paths) -> dict:
    """``evaluate.json``'s ``validation`` section: every compared controller (baselines and learned
    families, every seed) on the blind validation set that chose the learned families' training dynamics
    (:mod:`gptd3.evaluation.validation`). The default TD3_1's score here counts all of its seeds, where
    the choice counted the variants' seeds.

    Returns ``{family: ValidationSet.score}``.
    """
    root = str(paths.root)
    _, ctrls = compared(cfg, root)
    runs = [(f, n) for f, by_name in ctrls.items() for n in by_name]
    results = pmap(_validation_task, [(cfg, root, f, n) for f, n in runs], cfg.evaluate.workers, desc="validation")
    vset = _validation_set(cfg, root)
    return {
        fam: vset.score({n: steps for (f, n), steps in zip(runs, results, strict=True) if f == fam}) for fam in ctrls
    }


BASELINES = ("kanayama", "mppi")
"""The classical controllers every learned family's probability of improvement is taken over."""


def improvements(families: dict[str, dict]) -> dict[str, dict[str, dict[str, float]]]:
    """``{learned family: {baseline: {"settled", "speed"}}}``: rliable's probability that the family's runs score
    higher than the baseline's on a validation scenario (:func:`gptd3.evaluation.scores.probability_of_improvement`,
    on both scores), for the families of ``families`` (``evaluate.json``'s ``validation.families``) that are not
    classical (:data:`BASELINES` and PID)."""
    base = {
        b: scores.tables(list(families[b]["steps"].values()), families[b]["bounds"]) for b in BASELINES if b in families
    }
    out = {}
    for fam, d in families.items():
        if fam in (*BASELINES, "pid"):
            continue
        mine = scores.tables(list(d["steps"].values()), d["bounds"])
        out[fam] = {
            b: {k: scores.probability_of_improvement(mine[k], t[k]) for k in ("settled", "speed")}
            for b, t in base.items()
        }
    return out
