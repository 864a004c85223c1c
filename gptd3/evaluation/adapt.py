"""Adapting to a robot that changed in service: new samples on it, a warm refit of its GP, TD3_1 fine-tuned.

The loop of model-based learning (collect, refit, replan or retrain; PILCO, PETS, MBPO) brought to GPTD3:

1. :func:`collect`: ``max(adapt.new_samples)`` samples on the changed robot with the stage-01 protocol
   (random wheel commands held one control period, mean speeds over the second half of the hold, 3 %
   sensor noise); a budget N uses the first N, as if collection stopped there.
2. :func:`refit_candidates`: the robot's GP refitted warm, from its old standardisation and
   hyperparameters, on the new samples alone and on the new samples beside a window of the most recent
   old ones; :func:`choose` keeps the one with the lower error on a held-out grid measured on the
   changed robot (:func:`heldout`), never on the evaluation.
3. :func:`finetune`: TD3_1 from its trained weights for M learning steps in the refitted GP (the
   default TD3_1's training dynamics, on the changed robot only).

:mod:`gptd3.stages.adapt` (pipeline stage 06) runs the grid of changes, budgets and seeds and evaluates
on the true plant; :func:`recovery` reads its metrics for the claim and the finding.
"""

from __future__ import annotations

import copy
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from gptd3.agents.parts import rig
from gptd3.core.config import Config, PlantChange
from gptd3.models import gp as gp_mod
from gptd3.rl.batched import SeedBatch
from gptd3.rl.train import TrainJob
from gptd3.robot import data
from gptd3.robot.scenario import STARTS

REFITS = ("new_only", "windowed")
"""The refit candidates: the new samples alone, or beside the ``adapt.keep_old`` most recent old ones."""


def collect(cfg: Config, label: str, change: PlantChange) -> pd.DataFrame:
    """The largest budget of new samples on ``stage1.eval_robot`` as ``change`` leaves it; seeded from
    ``adapt.seed`` and the change's position in ``adapt.changes``, so every change gets its own commands."""
    labels = list(cfg.adapt.changes)
    if label not in labels:
        raise KeyError(f"adapt.changes: no change named {label!r} (have {labels})")
    rng = np.random.default_rng([cfg.adapt.seed, labels.index(label)])
    return data.robot_samples(rig(cfg), cfg.stage1.eval_robot, rng, max(cfg.adapt.new_samples), change)


def heldout(cfg: Config, change: PlantChange) -> pd.DataFrame:
    """Noise-free truth of the changed robot on an ``adapt.test_grid_n`` command grid, driven one command
    after the other in a fixed random order as stage 01's test set (columns u_l, u_r, v_prev, omega_prev,
    v_true, omega_true; ``*_prev``: the truth of the command driven before)."""
    u = data.command_grid(cfg.data, cfg.adapt.test_grid_n)
    order = np.random.default_rng([cfg.data.seed, 1]).permutation(len(u))
    v, om, v_prev, om_prev = (np.empty(len(u)) for _ in range(4))
    v[order], om[order], _ = data.drive(rig(cfg), cfg.stage1.eval_robot, u[order], change)
    v_prev[order], om_prev[order] = data.previous(v[order]), data.previous(om[order])
    return pd.DataFrame(
        {"u_l": u[:, 0], "u_r": u[:, 1], "v_prev": v_prev, "omega_prev": om_prev, "v_true": v, "omega_true": om}
    )


def refit(old: gp_mod.FittedGP, u: np.ndarray, y: np.ndarray, cfg: Config) -> gp_mod.FittedGP:
    """The GP of ``old``'s robot refitted on ``(u, y)``: its standardisation kept (so the hyperparameters
    mean the same), its hyperparameters the start of ``adapt.refit_iterations`` Adam iterations."""
    if len(u) == 0:
        raise ValueError("refit: no samples")
    x = (torch.tensor(u, dtype=gp_mod.DTYPE) - old.x_mean) / old.x_std
    t = (torch.tensor(y, dtype=gp_mod.DTYPE) - old.y_mean) / old.y_std
    lik = gp_mod.make_likelihood(old.noise_floor).to(gp_mod.DTYPE)
    model = gp_mod.BatchIndependentGP(x, t, lik, ard=old.ard).to(gp_mod.DTYPE)
    model.load_state_dict(old.model.state_dict())
    lik.load_state_dict(old.likelihood.state_dict())
    loss = gp_mod.optimise(model, lik, x, t, cfg.gp.learning_rate, cfg.adapt.refit_iterations, cfg.gp.seed)
    return gp_mod.FittedGP(model, lik, old.x_mean, old.x_std, old.y_mean, old.y_std, old.ard, old.noise_floor, loss)


def _xy(df: pd.DataFrame, columns: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    return df[list(columns)].to_numpy(), df[["v_meas", "omega_meas"]].to_numpy()


def refit_candidates(
    cfg: Config, old: gp_mod.FittedGP, old_samples: pd.DataFrame, new: pd.DataFrame
) -> dict[str, gp_mod.FittedGP]:
    """:data:`REFITS` for the new samples ``new`` (one robot's rows); ``old_samples`` are its stage-01 rows
    in the order they were driven. The refits have ``old``'s inputs (``gp.inputs`` of the run); every
    sample keeps the previous twist of its own sequence (the new samples start at rest)."""
    window = old_samples.tail(cfg.adapt.keep_old) if cfg.adapt.keep_old else old_samples.iloc[:0]
    return {
        "new_only": refit(old, *_xy(new, old.columns), cfg),
        "windowed": refit(old, *_xy(pd.concat([window, new], ignore_index=True), old.columns), cfg),
    }


def heldout_error(fg: gp_mod.FittedGP, test: pd.DataFrame) -> dict[str, float]:
    """RMSE of the posterior mean on the held-out truth: v (m/s), omega (rad/s), and their sum in units of
    the robot's old output spread (the score :func:`choose` ranks by)."""
    mean = fg.predict_mean(test[list(fg.columns)].to_numpy())
    err = mean - test[["v_true", "omega_true"]].to_numpy()
    rmse = np.sqrt(np.mean(err**2, axis=0))
    return {"rmse_v": float(rmse[0]), "rmse_omega": float(rmse[1]), "score": float(np.sum(rmse / fg.y_std.numpy()))}


def choose(candidates: dict[str, gp_mod.FittedGP], test: pd.DataFrame) -> tuple[str, dict[str, dict]]:
    """The candidate with the lowest held-out score (ties: the first), and every candidate's errors."""
    errors = {name: heldout_error(fg, test) for name, fg in candidates.items()}
    return min(errors, key=lambda n: errors[n]["score"]), errors


def finetune(
    models: Sequence, make_env: Callable, budgets: Sequence[int], cfg: Config, seeds: Sequence[int]
) -> Iterator:
    """Copies of the SB3 ``models`` (one per seed) trained on in ``make_env()``'s environment, all in one seed
    batch (:mod:`gptd3.rl.batched`); yields ``(M, tuned models)`` at every budget M of ``budgets`` (increasing,
    learning steps; each list is valid until the next one is asked for, the originals are left alone).

    One run per seed goes through every budget. Its replay buffer starts empty and it acts with its trained
    policy and stage 03's exploration noise from the first step (no random warm-up, which would throw the
    trained behaviour away), updating from the first transition on with the models' own Adam moments;
    ``seeds`` seed each run's random stream.
    """
    hp = cfg.stage1.td3.model_copy(update={"learning_starts": 0})
    jobs = [
        TrainJob(
            name=f"finetune_s{seed}",
            algo="td3",
            seed=seed,
            total_steps=max(budgets),
            checkpoint_every=max(max(budgets), 1),
            env_factory=make_env,
            policy=type(models[0].policy),
            hp=hp,
            out_dir=Path("."),
            ckpt_dir=Path("."),
            device=cfg.rl.device,
        )
        for seed in seeds
    ]
    batch = SeedBatch(jobs, [copy.deepcopy(m) for m in models])
    batch.start(seeded=True)
    for m in budgets:
        while batch.num_timesteps < m:
            batch.learn_step()
        yield m, [batch.model(i, moments=True) for i in range(batch.S)]


MAX_N, MAX_M, SETTLED, RATIO = 100, 5000, 0.95, 1.2
"""What "recovered" means (:func:`recovery`, the claim and the finding): within N <= MAX_N new samples and
M <= MAX_M fine-tuning steps, at least SETTLED of the runs settle from both test starts, with medians within
RATIO of the unchanged robot's."""


def recovery(metrics: dict, label: str, max_n: int = MAX_N, max_m: int = MAX_M, ratio: float = RATIO) -> dict:
    """How the adapted TD3_1 of ``adapt.json`` stands on changed robot ``label``: for every (N, M) with
    N <= ``max_n`` and 0 < M <= ``max_m``, the settled fraction from each test start and the median
    settling step over the unchanged robot's (the same seeds, stage 1). ``first`` is the cheapest budget
    (fewest samples, then fewest steps) that settles in at least 95 % of runs from both starts with medians
    within ``ratio`` of the unchanged robot's, or None; ``best`` the budget with the highest settled
    fraction from both starts."""
    per_f = metrics["controllers"][label]
    unchanged = metrics["unchanged_td3_1"]
    grid = []
    for m in metrics["finetune_steps"]:
        if not 0 < m <= max_m:
            continue
        for n_str, conds in per_f.get(f"td3_1_m{m}", {}).items():
            n = int(n_str)
            if n > max_n:
                continue
            frac = {s: conds[s]["settled_fraction"] for s in STARTS}
            rel = {
                s: None
                if conds[s]["settling_step_median"] is None or not unchanged[s]
                else conds[s]["settling_step_median"] / unchanged[s]
                for s in STARTS
            }
            ok = all(frac[s] >= SETTLED for s in STARTS) and all(rel[s] is not None and rel[s] <= ratio for s in STARTS)
            grid.append({"n": n, "m": m, "settled": frac, "median_over_unchanged": rel, "met": ok})
    met = sorted((g for g in grid if g["met"]), key=lambda g: (g["n"], g["m"]))
    best = max(grid, key=lambda g: (min(g["settled"].values()), -g["n"], -g["m"])) if grid else None
    base = per_f["td3_1"]["0"]
    return {
        "grid": grid,
        "first": met[0] if met else None,
        "best": best,
        "unadapted": {s: base[s]["settled_fraction"] for s in STARTS},
    }


def planner_recovery(metrics: dict, label: str, family: str = "mppi") -> dict:
    """The settled fractions from each test start of ``family`` (MPPI on the refitted GP) on changed robot
    ``label`` for every N, and ``first``: the fewest new samples N > 0 from which on it settles in at least
    95 % of runs from both starts (at that N and every larger one), or None."""
    per_n = metrics["controllers"][label][family]
    frac = {int(n): {s: conds[s]["settled_fraction"] for s in STARTS} for n, conds in per_n.items()}
    ok = {n: all(v >= SETTLED for v in f.values()) for n, f in frac.items()}
    ns = sorted(n for n in ok if n > 0)
    first = next((n for i, n in enumerate(ns) if all(ok[k] for k in ns[i:])), None)
    return {"settled": frac, "first": first}
