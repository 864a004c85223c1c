"""PID and Kanayama: arithmetic of the laws and closed-loop behaviour on the ideal robot."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.control import PID, Kanayama
from gptd3.envs.dynamics import make_dynamics
from gptd3.envs.tracking import TrackingEnv
from gptd3.evaluation import rollout, settling_step


def test_pid_law(cfg):
    pid = PID(cfg.baselines.pid, 40.0, 0.2)
    raw = np.array([0.1, 2.0, 0.01, -0.05, -1.0, 0.002])  # e_x, sum, delta, e_y, sum, delta
    a = pid.act(None, {"raw_obs": raw})
    ux = 20 * 0.1 + 2 * (2.0 * 0.2) + 0.1 * (0.01 / 0.2)
    uy = 8 * -0.05 + 5 * (-1.0 * 0.2) + 0.05 * (0.002 / 0.2)
    assert a == pytest.approx([ux / 40, uy / 40])
    assert pid.act(None, {"raw_obs": raw * 100}).tolist() == [1.0, -1.0]  # clipped to the action range


def test_kanayama_law(cfg):
    k = Kanayama(cfg.baselines.kanayama, cfg.robot, 40.0)
    info = {"ref_e_x": 0.02, "ref_e_y": -0.01, "ref_e_theta": 0.1, "ref_v": 0.168, "ref_omega": 0.21}
    g = cfg.baselines.kanayama
    v = 0.168 * np.cos(0.1) + g.k_x * 0.02
    w = 0.21 + 0.168 * (g.k_y * -0.01 + g.k_theta * np.sin(0.1))
    r, half = cfg.robot.wheel_radius_m, cfg.robot.axle_length_m / 2
    assert k.act(None, info) == pytest.approx([v / r / 40, w * half / r / 40])


def test_kanayama_tracks_the_ideal_robot(cfg):
    env = TrackingEnv(
        cfg, make_dynamics("nominal", cfg, ["follower_1"]), ["follower_1"], start=(0.0, 0.0, 0.0), record=True
    )
    ep = rollout(env, Kanayama(cfg.baselines.kanayama, cfg.robot, 40.0), seed=0)
    k = settling_step(ep.arrays["e_d"], cfg.scenario.settle_tol_m)
    assert k is not None and k < 1500
    assert ep.arrays["e_d"][-500:].max() < 0.01  # ideal actuators: near-exact tracking
