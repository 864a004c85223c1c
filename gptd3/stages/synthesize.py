"""Stage 01 ``synthesize``: noisy samples and the noise-free test set from the true plant."""

from __future__ import annotations

import time

from gptd3 import data as data_mod
from gptd3 import plots
from gptd3.config import Config, save_resolved
from gptd3.paths import Paths
from gptd3.stages.common import StageResult, write_csv


def run(cfg: Config, paths: Paths) -> StageResult:
    """Stage 01: noisy samples and the noise-free test set -> ``data/``; a figure of the samples."""
    t0 = time.perf_counter()
    samples = data_mod.synthesize_samples(cfg)
    test = data_mod.synthesize_test_set(cfg)
    write_csv(samples, paths.samples)
    write_csv(test, paths.test_set)
    save_resolved(cfg, paths.data / "config.json")
    fig = plots.plot_samples(samples)
    plots.save_figure(fig, paths.figure("data_samples"))
    summary = samples.groupby("robot", sort=False)[["v_meas", "omega_meas"]].agg(["min", "max", "std"])
    return StageResult(
        metrics={"n_samples": len(samples), "n_test": len(test), "robots": list(cfg.robot_names)},
        tables={"summary": summary},
        figures={"data_samples": fig},
        wall_seconds=time.perf_counter() - t0,
    )
