"""Stage 07 ``state_gp``: a GP that sees the robot's state, against the paper's, on each motor model.

For each motor model of ``state_gp.motors``: both GPs (``gp.inputs`` ``command`` and
``command_and_twist``) of every robot on the same stage-01 samples, their one-step error on the held-out
sequence and top speed, and GP-MPPI (and, on ``state_gp.td3_motors``, TD3_1 trained in each GP) on the
true plant of those motors, from both test starts and the figure-eight grid (see
:mod:`gptd3.evaluation.state_gp`).

Writes ``models/state_gp/<motors>/<inputs>/`` (the GPs and the TD3_1 models trained in them),
``reports/metrics/state_gp.json`` and ``reports/recordings/state_gp.rrd`` (the test-start episodes).
"""

from __future__ import annotations

import time

import pandas as pd

from gptd3.core.config import Config
from gptd3.core.paths import Paths
from gptd3.core.progress import Progress
from gptd3.evaluation import state_gp as sg
from gptd3.evaluation.parallel import shared_pools
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.runner import run_jobs
from gptd3.stages.common import StageResult, read_samples, read_test_set, save_figures, write_metrics
from gptd3.viz.figures.state_gp import plot_state_gp
from gptd3.viz.layouts import record_tracking


def fit(cfg: Config, paths: Paths, run: tuple) -> dict:
    """Both GPs of every robot on each motor model's samples, saved; their errors and top speeds."""
    out = {}
    with Progress(len(cfg.state_gp.motors) * len(sg.INPUTS), "state-aware GP: fits", unit="GP set") as bar:
        for motors in cfg.state_gp.motors:
            cm = sg.motors_config(cfg, motors)
            samples, test = sg.protocol_data(cfg, motors, run)
            out[motors] = {}
            for inputs in sg.INPUTS:
                t0 = time.perf_counter()
                models, _ = gp_mod.fit_all(samples, sg.inputs_config(cm, inputs).gp, cfg.robot_names)
                gp_mod.save_models(models, paths.state_gp_models(motors, inputs))
                out[motors][inputs] = {
                    "one_step": sg.one_step_error(models, test, cfg.state_gp.bootstrap, cfg.gp.seed),
                    "top_speed_m_s": sg.speeds(cm, FastGPPredictor(models)),
                    "fit_seconds": round(time.perf_counter() - t0, 2),
                }
                bar.update(1)
    return out


def conditions(cfg: Config, paths: Paths) -> list[dict]:
    """Every (motors, inputs, family) evaluated on the true plant, TD3_1 trained first where asked."""
    jobs = {
        (m, i): sg.td3_jobs(sg.motors_config(cfg, m), paths, m, i) for m in cfg.state_gp.td3_motors for i in sg.INPUTS
    }
    run_jobs(
        [j for js in jobs.values() for j in js],
        cfg.state_gp.workers,
        desc="state-aware GP: TD3_1",
        configured=cfg.runner,
    )
    out = []
    for motors in cfg.state_gp.motors:
        cm = sg.motors_config(cfg, motors)
        for inputs in sg.INPUTS:
            gp_path = str(paths.state_gp_models(motors, inputs))
            base = {"motors": motors, "inputs": inputs, "cm": sg.inputs_config(cm, inputs), "gp_path": gp_path}
            out.append({**base, "family": "mppi", "models": ()})
            if (motors, inputs) in jobs:
                out.append(
                    {**base, "family": "td3_1", "models": tuple(str(j.model_path) for j in jobs[motors, inputs])}
                )
    return out


@shared_pools()  # its sweeps share one set of worker processes
def run(cfg: Config, paths: Paths) -> StageResult:
    """Stage 07: fit, train, evaluate, write the metrics and the recording."""
    t0 = time.perf_counter()
    run_data = (read_samples(cfg, paths), read_test_set(cfg, paths))
    models = fit(cfg, paths, run_data)
    conds = conditions(cfg, paths)
    rows = sg.run_evaluations(cfg, conds)
    control: dict = {}
    shown = []
    for c, rs in zip(conds, rows, strict=True):
        predictor = FastGPPredictor(gp_mod.load_models(c["gp_path"]))
        summary = sg.summarise(cfg, c["cm"], predictor, rs)
        control.setdefault(c["motors"], {}).setdefault(c["inputs"], {})[c["family"]] = summary
        for r in rs:
            if r["path"] is None:
                tab = f"{r['backend']}_{c['motors']}"  # one recording tab per motor model
                shown.append(
                    {**r, "family": c["family"], "backend": tab, "controller": f"{c['inputs']}/{r['controller']}"}
                )
    metrics = {
        "profile": cfg.profile,
        "motors": list(cfg.state_gp.motors),
        "inputs": {i: list(cols) for i, cols in gp_mod.INPUTS.items()},
        "run_motors": cfg.plant.motors,
        "td3_motors": list(cfg.state_gp.td3_motors),
        "td3_seeds": list(cfg.state_gp.td3_seeds),
        "td3_dynamics": cfg.state_gp.td3_dynamics,
        "eval_robot": cfg.stage1.eval_robot,
        "plant_noise_runs": {"starts": cfg.stage1.eval_plant_episodes, "grid": cfg.evaluate.grid.plant_noise_runs},
        "gp": models,
        "control": control,
    }
    figures = {"state_gp": plot_state_gp(metrics)}
    save_figures(figures, paths)
    tabs = {f"plant_{m}": f"true plant, {m} motors" for m in cfg.state_gp.motors}
    record_tracking(shown, cfg.scenario, paths.recordings / "state_gp.rrd", name="state_gp", titles=tabs)
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_metrics(paths, "state_gp", metrics)
    table = pd.DataFrame(
        [
            {"motors": m, "inputs": i, "robot": r, **{f"{o}_mse/noise": d[o]["mse_over_noise"] for o in gp_mod.OUTPUTS}}
            for m, per_i in models.items()
            for i, v in per_i.items()
            for r, d in v["one_step"].items()
        ]
    )
    return StageResult(metrics, {"one_step": table}, figures, metrics["wall_seconds"], episodes=shown)
