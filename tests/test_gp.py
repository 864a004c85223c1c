"""GP models: the fast predictor equals GPyTorch, accuracy filters the noise, save/load round trips."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from gptd3.agents import parts
from gptd3.models import gp
from gptd3.models.predictor import FastGPPredictor


def test_fast_predictor_matches_gpytorch(fitted_gps):
    fast = FastGPPredictor(fitted_gps)
    rng = np.random.default_rng(3)
    u = rng.uniform(-55, 55, size=(len(fast), 64, 2))  # includes a little extrapolation
    idx = np.arange(len(fast))
    mu, var = fast.mean_var(u, idx)
    mu_batched = fast.mean(u, idx)
    for b, name in enumerate(fast.names):
        ref_mu, ref_var = fitted_gps[name].predict(u[b])
        assert np.max(np.abs(mu[b] - ref_mu) / np.abs(ref_mu)) < 1e-5
        assert np.max(np.abs(var[b] - ref_var) / np.abs(ref_var)) < 1e-5
        assert np.max(np.abs(mu_batched[b] - ref_mu) / np.abs(ref_mu)) < 1e-5
        np.testing.assert_allclose(fitted_gps[name].predict_mean(u[b]), ref_mu, rtol=1e-9)
    # the one-query-per-robot hot path, robots in any order and repeated
    order = np.array([1, 0, 1])
    one = fast.mean(u[order, 0], order)
    for j, r in enumerate(order):
        ref_mu, _ = fitted_gps[fast.names[r]].predict(u[r, :1])
        assert np.max(np.abs(one[j] - ref_mu[0]) / np.abs(ref_mu[0])) < 1e-5


@pytest.fixture(scope="module")
def kinematic(cfg):
    """Data of the kinematic plant (a static map: nothing but the sensor noise to filter) and its GP."""
    from gptd3.core.config import with_overrides
    from gptd3.robot import data

    kcfg = with_overrides(cfg, {"plant.backend": "kinematic"})
    samples, test = data.synthesize_samples(parts.rig(kcfg)), data.synthesize_test_set(parts.rig(kcfg))
    models, _ = gp.fit_all(samples, kcfg.gp, ["follower_1"])
    return models, test


def test_gp_filters_the_noise_of_a_static_map(kinematic):
    """Seeded accuracy: the posterior mean is closer to the truth than the measurements were."""
    models, test = kinematic
    m = gp.accuracy_metrics(models, test[test.robot.isin(list(models))])
    for name, row in m["per_robot"].items():
        assert row["mse_v"] < 0.8 * row["noise_var_v"], name
        assert row["mse_omega"] < 0.8 * row["noise_var_omega"], name
        assert row["nmse_v"] < 2e-3 and row["nmse_omega"] < 2e-3
        assert 0.0 < row["coverage_2sigma_v"] <= 1.0
    # the learned noise is about the 3 % sensor noise (v up to 0.375 m/s)
    hp = models["follower_1"].hyperparameters()
    assert 1e-6 < hp["v"]["noise_var"] < 1e-4
    assert set(hp["v"]["lengthscale"]) == {"u_l", "u_r"}


def test_gp_on_the_paper_s_robot_fits_to_the_sensor_noise(fitted_gps, samples_and_test):
    """On the paper's robot a 0.2 s-hold sample measures the command's steady response (the previous command's
    transient is below the sensor noise), so the GP of the command alone fits the held-out truth to below the
    noise variance and its learned noise is the sensor noise."""
    _, test = samples_and_test
    m = gp.accuracy_metrics(fitted_gps, test[test.robot.isin(list(fitted_gps))])
    for name, row in m["per_robot"].items():
        for o in ("v", "omega"):
            assert row[f"history_ms_{o}"] < row[f"noise_var_{o}"], name
            assert row[f"mse_{o}"] < row[f"noise_var_{o}"], name
        noise = fitted_gps[name].hyperparameters()["v"]["noise_var"]
        assert 0.5 * row["noise_var_v"] < noise < 3 * row["noise_var_v"], name


def test_save_load_round_trip(fitted_gps, tmp_path):
    path = tmp_path / "gp.pt"
    gp.save_models(fitted_gps, path)
    raw = torch.load(path, weights_only=True)  # plain tensors only
    assert set(raw) == set(fitted_gps)
    loaded = gp.load_models(path)
    u = np.random.default_rng(0).uniform(-50, 50, (10, 2))
    for name in fitted_gps:
        a = fitted_gps[name].predict(u)
        b = loaded[name].predict(u)
        np.testing.assert_allclose(a[0], b[0], rtol=1e-12)
        np.testing.assert_allclose(a[1], b[1], rtol=1e-12)
    with pytest.raises(FileNotFoundError, match="fit_gp stage"):
        gp.load_models(tmp_path / "missing.pt")


def test_predictor_unknown_robot(fitted_gps):
    with pytest.raises(KeyError, match="no GP for robot"):
        FastGPPredictor(fitted_gps).index(["leader"])
