"""Stage 02 ``fit_gp``: one batch-independent two-output GP per robot, scored on the held-out set."""

from __future__ import annotations

import time

import pandas as pd

from gptd3.core.config import Config, save_resolved
from gptd3.core.io import write_json
from gptd3.core.paths import Paths
from gptd3.models import gp as gp_mod
from gptd3.stages.common import StageResult, read_samples, read_test_set, save_figures, write_metrics
from gptd3.viz.figures.models import plot_calibration, plot_gp_surface, plot_transient


def run(cfg: Config, paths: Paths) -> StageResult:
    """Stage 02: fit each robot's GP, save it, score it on the held-out set, plot Fig. 6 and calibration."""
    t0 = time.perf_counter()
    samples = read_samples(cfg, paths)  # both checked before anything is fitted or written
    test = read_test_set(cfg, paths)
    models, fit_seconds = gp_mod.fit_all(samples, cfg.gp, cfg.robot_names)
    gp_mod.save_models(models, paths.gp_models)
    write_json(
        paths.gp_meta,
        {
            "robots": list(models),
            "outputs": list(gp_mod.OUTPUTS),
            "inputs": list(gp_mod.INPUTS[cfg.gp.inputs]),
            "hyperparameters": {n: m.hyperparameters() for n, m in models.items()},
            "final_mll": {n: m.final_mll for n, m in models.items()},
        },
    )
    save_resolved(cfg, paths.gp_dir / "config.json")
    metrics = gp_mod.accuracy_metrics(models, test)
    metrics["fit_seconds"] = round(fit_seconds, 3)
    metrics["profile"] = cfg.profile

    robot = cfg.gp.figure_robot
    rows = test[test["robot"] == robot]
    mean, _ = models[robot].predict(rows[list(models[robot].columns)].to_numpy())
    errors = {}
    for name, fg in models.items():
        df = test[test["robot"] == name]
        mu, var = fg.predict(df[list(fg.columns)].to_numpy())
        errors[name] = {
            o: (mu[:, j] - df[f"{o}_true"].to_numpy(), var[:, j] ** 0.5) for j, o in enumerate(gp_mod.OUTPUTS)
        }
    figures = {
        "gp_fig6": plot_gp_surface(rows, mean[:, 0], samples[samples["robot"] == robot], robot),
        "gp_calibration": plot_calibration(errors),
        "gp_transient": plot_transient(rows, mean, robot),  # what the previous command leaves in a sample
    }
    save_figures(figures, paths)
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 2)
    write_metrics(paths, "gp", metrics)
    table = pd.DataFrame(metrics["per_robot"]).T
    return StageResult(metrics, {"accuracy": table}, figures, metrics["wall_seconds"], policies={"gp": models})
