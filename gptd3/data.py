"""Stage 01: synthetic sensor data from the true plant (paper 5.2).

Per robot, ``n_samples`` wheel commands are drawn uniform in the command square and each is held for
``hold_s`` seconds. The pose integrates the noiseless truth; the measured ``v``, ``omega`` carry the
relative Gaussian sensor noise. A separate, noise-free test set on a regular grid of commands measures
GP accuracy.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from gptd3.config import Config
from gptd3.plant import TruePlant

SAMPLE_COLUMNS = ("robot", "sample", "t_s", "u_l", "u_r", "v_meas", "omega_meas", "x", "y", "theta")
TEST_COLUMNS = ("robot", "u_l", "u_r", "v_true", "omega_true", "noise_var_v", "noise_var_omega")


def synthesize_samples(cfg: Config) -> pd.DataFrame:
    """Noisy training samples for every robot (columns :data:`SAMPLE_COLUMNS`)."""
    d = cfg.data
    rng = np.random.default_rng(d.seed)
    plant = TruePlant(cfg, cfg.robot_names)
    n_sub = max(1, round(d.hold_s / cfg.scenario.dt_s))
    frames = []
    for i, name in enumerate(plant.names):
        u = rng.uniform(-d.command_limit_rad_s, d.command_limit_rad_s, size=(d.n_samples, 2))
        idx = np.full(d.n_samples, i)
        v, om = plant.twist(u, idx)
        v_meas, om_meas = plant.add_speed_noise(v, om, rng)
        poses = np.zeros((d.n_samples, 3))
        pose = np.zeros((1, 3))
        for k in range(d.n_samples):  # the robot drives the commands one after the other
            pose = plant.step(pose, u[k : k + 1], n_sub, cfg.scenario.dt_s, None, idx[k : k + 1])[:, -1]
            poses[k] = pose[0]
        frames.append(
            pd.DataFrame(
                {
                    "robot": name,
                    "sample": np.arange(d.n_samples),
                    "t_s": (np.arange(d.n_samples) + 1) * n_sub * cfg.scenario.dt_s,
                    "u_l": u[:, 0],
                    "u_r": u[:, 1],
                    "v_meas": v_meas,
                    "omega_meas": om_meas,
                    "x": poses[:, 0],
                    "y": poses[:, 1],
                    "theta": poses[:, 2],
                }
            )
        )
    return pd.concat(frames, ignore_index=True)


def command_grid(cfg: Config, n: int | None = None) -> np.ndarray:
    """Centres of an ``n x n`` grid over the command square, shape ``(n*n, 2)``."""
    n = n or cfg.data.test_grid_n
    lim = cfg.data.command_limit_rad_s
    edges = np.linspace(-lim, lim, n + 1)
    c = (edges[:-1] + edges[1:]) / 2.0
    ul, ur = np.meshgrid(c, c, indexing="ij")
    return np.stack([ul.ravel(), ur.ravel()], axis=-1)


def synthesize_test_set(cfg: Config) -> pd.DataFrame:
    """Noise-free held-out truth on the command grid (columns :data:`TEST_COLUMNS`).

    ``noise_var_*`` is the variance the sensor noise has at that input, (frac * value)^2, so that GP
    errors can be compared with the noise the GP had to filter.
    """
    plant = TruePlant(cfg, cfg.robot_names)
    u = command_grid(cfg)
    frac2 = plant.speed_noise_frac**2
    frames = []
    for i, name in enumerate(plant.names):
        v, om = plant.twist(u, np.full(len(u), i))
        frames.append(
            pd.DataFrame(
                {
                    "robot": name,
                    "u_l": u[:, 0],
                    "u_r": u[:, 1],
                    "v_true": v,
                    "omega_true": om,
                    "noise_var_v": frac2 * v**2,
                    "noise_var_omega": frac2 * om**2,
                }
            )
        )
    return pd.concat(frames, ignore_index=True)
