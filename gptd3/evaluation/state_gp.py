"""A GP that sees the robot's state against the paper's GP, on each motor model (pipeline stage 07).

The paper's GP maps the wheel command to the body twist, ``(u_l, u_r) -> (v, omega)``: right for motors
that reach a command within one control period, wrong for motors that do not (the ``torque_limited``
robot), where the same command gives a different twist after different previous commands. The GP of
``gp.inputs: command_and_twist`` also takes the twist measured on the hold before,
``(u_l, u_r, v_prev, omega_prev) -> (v, omega)``: the smallest step from the paper's model to the
state-and-action transition models of model-based RL (PILCO, PETS, MBPO). The stage-01 samples are already
a sequence (each hold continues from the one before), so the data protocol is the same for both.

For every motor model of ``state_gp.motors`` (the run's own motors read stage 01's files; another motor
model gets its samples and held-out sequence from the same protocol and seeds), both GPs of every robot are
fitted on the same samples and measured:

* the one-step error on the held-out sequence (noise-free, the commands of the test grid driven one after
  another in a fixed random order), per robot and output, over the mean sensor-noise variance, with a
  bootstrap interval over the held-out points (:func:`one_step_error`);
* the evaluated robot's top speed on each GP, a command held (for the state-aware GP its fixed point,
  :func:`~gptd3.evaluation.reachability.held_twist`), against the true robot's steady state;
* GP-MPPI planning on each GP and driving the true plant of those motors, from both test starts and from
  the feasible starts of the figure-eight grid (``evaluate.grid``);
* on ``state_gp.td3_motors``, TD3_1 trained in each GP (``state_gp.td3_dynamics``, seeds
  ``state_gp.td3_seeds``) and evaluated the same way. Its observation is the paper's six inputs: it does
  not see the twist.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gptd3.agents import parts
from gptd3.agents.jobs import td3_1_jobs
from gptd3.agents.parts import rig
from gptd3.agents.trackers import PolicyController
from gptd3.core.config import Config, with_overrides
from gptd3.core.paths import Paths
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.evaluation.generalisation import PLANT_BLOCK, grid_feasibility, grid_starts, grid_summary
from gptd3.evaluation.metrics import median_or_none, settled_fraction
from gptd3.evaluation.parallel import built_from, pmap, worker_cached
from gptd3.evaluation.reachability import gp_top_speed, true_top_speed
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.saved import load_model
from gptd3.rl.train import TrainJob
from gptd3.robot import data
from gptd3.robot.scenario import STARTS

INPUTS = tuple(gp_mod.INPUTS)
"""The compared ``gp.inputs``: the paper's first."""


def motors_config(cfg: Config, motors: str) -> Config:
    """``cfg`` with the true plant's motors set to ``motors``."""
    return cfg if cfg.plant.motors == motors else with_overrides(cfg, {"plant.motors": motors})


def inputs_config(cfg: Config, inputs: str) -> Config:
    """``cfg`` with ``gp.inputs`` set to ``inputs``."""
    return cfg if cfg.gp.inputs == inputs else with_overrides(cfg, {"gp.inputs": inputs})


def protocol_data(cfg: Config, motors: str, run: tuple[pd.DataFrame, pd.DataFrame]) -> tuple[pd.DataFrame, ...]:
    """The stage-01 samples and held-out sequence of robots with ``motors``: the run's own (``run``) for
    ``plant.motors``, else drawn by the same protocol and seeds on those motors."""
    if motors == cfg.plant.motors:
        return run
    cm = motors_config(cfg, motors)
    return data.synthesize_samples(rig(cm)), data.synthesize_test_set(rig(cm))


def one_step_error(models: dict[str, gp_mod.FittedGP], test: pd.DataFrame, n_boot: int, seed: int) -> dict:
    """Per robot and output: the one-step MSE of the posterior mean on the held-out sequence, the mean
    sensor-noise variance on it, their ratio, and the 95 % bootstrap interval of the MSE (resampling the
    held-out points, ``n_boot`` times from ``seed``)."""
    rng = np.random.default_rng(seed)
    out = {}
    for name, fg in models.items():
        df = test[test["robot"] == name]
        mean = fg.predict_mean(df[list(fg.columns)].to_numpy())
        idx = rng.integers(0, len(df), size=(n_boot, len(df)))
        row = {}
        for j, o in enumerate(gp_mod.OUTPUTS):
            sq = (mean[:, j] - df[f"{o}_true"].to_numpy()) ** 2
            noise = float(df[f"noise_var_{o}"].mean())
            lo, hi = np.percentile(sq[idx].mean(axis=1), [2.5, 97.5])
            row[o] = {
                "mse": float(sq.mean()),
                "mse_ci95": [float(lo), float(hi)],
                "noise_var": noise,
                "mse_over_noise": float(sq.mean() / noise),
            }
        out[name] = row
    return out


# ----------------------------------------------------------------------------------------------- evaluation


def _controllers(cfg: Config, gp_path: str, family: str, models: tuple[str, ...]) -> tuple:
    """The predictor of ``gp_path`` and ``{run name: controller}`` of ``family`` (once per worker)."""

    def build():
        predictor = FastGPPredictor(gp_mod.load_models(gp_path))
        if family == "mppi":
            return predictor, {"mppi": parts.mppi(cfg, predictor)}
        names = [p.rsplit("/", 1)[-1][:-4] for p in models]
        return predictor, {n: PolicyController(load_model(p), n) for n, p in zip(names, models, strict=True)}

    return worker_cached(("state_gp", family, built_from(cfg, gp_path, *models)), build)


def _task(cfg: Config, gp_path: str, family: str, models: tuple[str, ...], starts: list, path: str | None, runs: int):
    """Episodes of one family in one GP's condition on the true plant of ``cfg``'s motors."""
    predictor, ctrls = _controllers(cfg, gp_path, family, models)
    rows = tracking.evaluate(
        cfg,
        {family: ctrls},
        predictor,
        starts=starts,
        backends=("plant",),
        path=path,
        keep_traces=path is None,
        noise_runs=runs,
    )
    for r in rows:
        r["start"] = r["start"] if isinstance(r["start"], str) else list(r["start"])
    return rows


def evaluation_tasks(cfg: Config, cm: Config, gp_path: str, family: str, models: tuple[str, ...]) -> list[tuple]:
    """The tasks of one (motors, inputs, family): the test starts, then the grid in blocks."""
    g = cfg.evaluate.grid
    tasks = [(cm, gp_path, family, models, list(STARTS), None, cfg.stage1.eval_plant_episodes)]
    starts = grid_starts(cfg)
    for p in g.plant_paths:
        tasks += [
            (cm, gp_path, family, models, starts[i : i + PLANT_BLOCK], p, g.plant_noise_runs)
            for i in range(0, len(starts), PLANT_BLOCK)
        ]
    return tasks


def summarise(cfg: Config, cm: Config, predictor: FastGPPredictor, rows: list[dict]) -> dict:
    """Settled fraction and median settling of one (motors, inputs, family): per test start, and per grid
    path over its feasible starts (the true robot's top speed on those motors)."""
    out: dict = {"starts": {}, "grid": {}}
    for s in STARTS:
        steps = [r["settling_step"] for r in rows if r["start"] == s]
        out["starts"][s] = {
            "settled_fraction": settled_fraction(steps),
            "settling_step_median": median_or_none(steps),
            "settling_steps": steps,
        }
    for p in cfg.evaluate.grid.plant_paths:
        feas = grid_feasibility(cm, predictor, p, "plant")
        mine = [r for r in rows if r.get("path") == p]
        fam = grid_summary(cm, mine, {s: f["feasible"] for s, f in feas.items()})
        only = next(iter(fam.values()))
        only.pop("grid_settled_fraction")
        out["grid"][p] = {**only, "n_infeasible": sum(not f["feasible"] for f in feas.values())}
    return out


def run_evaluations(cfg: Config, conditions: list[dict]) -> list[list[dict]]:
    """Every condition's episodes (``conditions``: dicts of cm, gp_path, family, models), in parallel."""
    tasks, owner = [], []
    for i, c in enumerate(conditions):
        for t in evaluation_tasks(cfg, c["cm"], c["gp_path"], c["family"], c["models"]):
            tasks.append(t)
            owner.append((i, t[5]))
    results = pmap(_task, tasks, cfg.state_gp.workers, desc="state-aware GP: true plant")
    rows: list[list[dict]] = [[] for _ in conditions]
    for (i, path), chunk in zip(owner, results, strict=True):
        for r in chunk:
            r["path"] = path
            rows[i].append(r)
    return rows


def td3_jobs(cfg: Config, paths: Paths, motors: str, inputs: str) -> list[TrainJob]:
    """TD3_1 of ``state_gp.td3_seeds`` trained in the GPs of ``motors`` and ``inputs``."""
    sg = cfg.state_gp
    d = paths.state_gp_dir(motors, inputs)
    return td3_1_jobs(
        cfg,
        paths.state_gp_models(motors, inputs),
        sg.td3_dynamics,
        sg.td3_seeds,
        out_dir=d,
        ckpt_dir=paths.checkpoints,
        prefix=f"td3_1_{motors}_{inputs}",
        extra={"motors": motors, "gp_inputs": inputs},
    )


def speeds(cm: Config, predictor: FastGPPredictor) -> dict[str, float]:
    """The evaluated robot's top speed on ``predictor`` (a command held) and on the true robot of ``cm``."""
    robot = cm.stage1.eval_robot
    gp_v, true_v = gp_top_speed(cm, predictor, robot), true_top_speed(cm, robot)
    return {"gp": gp_v, "true_steady_state": true_v, "gp_over_true": gp_v / true_v}
