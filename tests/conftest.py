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

import numpy as np  # noqa: E402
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


def _steps_as_alone(factory, seeds) -> None:
    """Step ``len(seeds)`` environments of ``factory`` as one :class:`~gptd3.envs.seed_batch.SeedTrackingEnvs`
    and as many stepped alone, past two episode ends, with the same random actions: every observation,
    reward and episode end is the same, to the bit."""
    from gptd3.envs.seed_batch import SeedTrackingEnvs, supported

    alone = [factory() for _ in seeds]
    batch = SeedTrackingEnvs([factory() for _ in seeds])
    assert supported(batch.envs)
    first = np.stack([e.reset(seed=s)[0] for e, s in zip(alone, seeds, strict=True)])
    np.testing.assert_array_equal(batch.reset(seeds), first)
    rng = np.random.default_rng(0)
    ends = 0
    for k in range(2 * (alone[0].max_k // alone[0].n_sub) + 3):
        act = rng.uniform(-1, 1, (len(seeds), 2)).astype(np.float32)
        obs, rew, ended, final = batch.step(act)
        for i, e in enumerate(alone):
            o, r, term, trunc, _ = e.step(act[i])
            assert not term and trunc == ended, k
            assert r == rew[i], (k, i)
            if trunc:
                np.testing.assert_array_equal(final[i], o)
                o, _ = e.reset()
            np.testing.assert_array_equal(obs[i], o)
        ends += ended
    assert ends == 2


@pytest.fixture
def steps_as_alone():
    """:func:`_steps_as_alone`, for the tests of the batched training environments."""
    return _steps_as_alone


@pytest.fixture(scope="module")
def gp_root(all_gps, tmp_path_factory):
    """A run root holding only fitted GPs (``models/gp/gp_models.pt``), one per test module."""
    from gptd3.core.paths import Paths
    from gptd3.models.gp import save_models

    root = tmp_path_factory.mktemp("root")
    save_models(all_gps, Paths(root).gp_models)
    return root
