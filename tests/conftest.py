"""Shared fixtures: the repo's config, small fitted GPs, and one smoke-profile run of the notebooks."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import matplotlib
import pytest

matplotlib.use("Agg")

from gptd3.config import Config, load_config  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params.yaml"


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def paper_claim_ids() -> set[str]:
    """The claims of DESIGN section 4 that every evaluate.json must have a row for."""
    return {
        "gp_mse",
        "td3_1_origin",
        "pid_origin",
        "td3_1_untrained",
        "pid_untrained",
        "gptd3_reward",
        "gptd3_k960",
        "joint_training",
        "reward_literal",
    }


@pytest.fixture(scope="session")
def cfg() -> Config:
    """The default profile of the committed params.yaml."""
    return load_config(PARAMS, "default")


@pytest.fixture(scope="session")
def smoke_cfg() -> Config:
    return load_config(PARAMS, "smoke")


@pytest.fixture(scope="session")
def samples_and_test(cfg):
    from gptd3 import data

    return data.synthesize_samples(cfg), data.synthesize_test_set(cfg)


@pytest.fixture(scope="session")
def fitted_gps(cfg, samples_and_test):
    """GPs of two robots, fitted with the default settings (a few seconds)."""
    from gptd3 import gp

    samples, _ = samples_and_test
    models, _ = gp.fit_all(samples, cfg.gp, ["follower_1", "follower_4"])
    return models


@pytest.fixture(scope="session")
def all_gps(cfg, samples_and_test):
    """GPs of every robot with a short fit (enough for environments and controllers in tests)."""
    from gptd3 import gp

    samples, _ = samples_and_test
    g = dataclasses.replace(cfg.gp, iterations=80)
    models, _ = gp.fit_all(samples, g, cfg.robot_names)
    return models


def pytest_configure(config):
    os.environ.setdefault("MPLBACKEND", "Agg")
