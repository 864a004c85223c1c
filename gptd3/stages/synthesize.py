"""Stage 01 ``synthesize``: noisy samples and the noise-free test set from the true plant."""

from __future__ import annotations

import time

from gptd3.agents.parts import rig
from gptd3.core.config import Config, save_resolved
from gptd3.core.paths import Paths
from gptd3.robot import data as data_mod
from gptd3.stages.common import StageResult, save_figures, write_csv, write_metrics
from gptd3.viz.figures.models import plot_samples


def run(cfg: Config, paths: Paths) -> StageResult:
    """Stage 01: noisy samples and the noise-free test set -> ``data/``; a figure of the samples."""
    t0 = time.perf_counter()
    samples = data_mod.synthesize_samples(rig(cfg))
    test = data_mod.synthesize_test_set(rig(cfg))
    write_csv(samples, paths.samples)
    write_csv(test, paths.test_set)
    save_resolved(cfg, paths.data / "config.json")
    figures = {"data_samples": plot_samples(samples)}
    save_figures(figures, paths)
    summary = samples.groupby("robot", sort=False)[["v_meas", "omega_meas"]].agg(["min", "max", "std"])
    metrics = {
        "profile": cfg.profile,
        "robots": list(cfg.robot_names),
        "n_samples_per_robot": cfg.data.n_samples,
        "n_test_per_robot": cfg.data.test_grid_n**2,
        "motors": cfg.plant.motors,
        "chassis": cfg.plant.chassis,
        "mu_g_m_s2": round(9.81 * cfg.plant.physics.tyre_friction[0], 3),
        "motor_response": data_mod.motor_metrics(rig(cfg), test),
        "wall_seconds": round(time.perf_counter() - t0, 2),
    }
    write_metrics(paths, "data", metrics)
    return StageResult(metrics, {"summary": summary}, figures, metrics["wall_seconds"])
