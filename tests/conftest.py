"""Shared fixtures: the repo's config, small fitted GPs, and one smoke-profile run of the notebooks.

First of all it pins the numerical code paths (:func:`gptd3.core.numerics.pin`) as the stage runner does, before
anything imports torch or NumPy: the tests compute what the pipeline computes, and the runs they start inherit it.
"""

from __future__ import annotations

import sys

from gptd3.core.numerics import pin

pin()
for _module in ("torch", "numpy"):
    assert _module not in sys.modules, f"{_module} was imported before tests/conftest.py could pin its code paths"

from pathlib import Path  # noqa: E402

import pytest  # noqa: E402

from gptd3.agents import parts  # noqa: E402
from gptd3.core.config import Config, load_config  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
PARAMS = REPO / "params.yaml"


@pytest.fixture(scope="session")
def repo() -> Path:
    return REPO


@pytest.fixture(scope="session")
def cfg() -> Config:
    """The default profile of the committed params.yaml."""
    return load_config(PARAMS, "default")


@pytest.fixture(scope="session")
def smoke_cfg() -> Config:
    return load_config(PARAMS, "smoke")


@pytest.fixture(scope="session")
def samples_and_test(cfg):
    from gptd3.robot import data

    return data.synthesize_samples(parts.rig(cfg)), data.synthesize_test_set(parts.rig(cfg))


@pytest.fixture(scope="session")
def fitted_gps(cfg, samples_and_test):
    """GPs of two robots, fitted with the default settings (a few seconds)."""
    from gptd3.models import gp

    samples, _ = samples_and_test
    models, _ = gp.fit_all(samples, cfg.gp, ["follower_1", "follower_4"])
    return models


@pytest.fixture(scope="session")
def all_gps(cfg, samples_and_test):
    """GPs of every robot with a short fit (enough for environments and controllers in tests)."""
    from gptd3.models import gp

    samples, _ = samples_and_test
    g = cfg.gp.model_copy(update={"iterations": 80})
    models, _ = gp.fit_all(samples, g, cfg.robot_names)
    return models


def pytest_collection_modifyitems(items):
    """The pipeline's smoke run (``test_pipeline.py``) first: it is the longest file, so under pytest-xdist
    (``make test`` spreads the files over the cores) the other files run beside it instead of after it."""
    items.sort(key=lambda item: item.path.name != "test_pipeline.py")
