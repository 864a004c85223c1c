"""PID and Kanayama: arithmetic of the laws and closed-loop behaviour on the ideal robot."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.control import CONTROLLERS, ControllerFamily, build_controllers, families, register
from gptd3.envs.dynamics import make_dynamics
from gptd3.envs.tracking import TrackingEnv
from gptd3.evaluation.metrics import settling_step
from gptd3.evaluation.tracking import rollout
from gptd3.laws import PID, Kanayama
from gptd3.paths import Paths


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


def test_registry_builds_every_family_from_config(cfg, tmp_path):
    """The table lists the baselines, the learned family and the ablations; baselines build from the config
    alone, learned families from their trained models (and say which command makes them)."""
    assert [f.name for f in families("baseline")] == ["pid", "kanayama", "mppi"]
    assert [f.name for f in families("learned")] == ["td3_1", "td3_residual"]
    dynamics = ("mean", "posterior", "randomised")
    variants = [f"{fam}_{v}" for fam in ("td3_1", "td3_residual") for v in dynamics]
    assert [f.name for f in families("variant")] == variants
    assert {f.name for f in families("ablation")} == {"td3_1_nominal", "td3_1_literal"}
    assert all(f.jobs is not None for f in families("learned", "variant", "ablation"))
    ctrls = {f.name: f.build(cfg, Paths(tmp_path)) for f in families("baseline") if f.name != "mppi"}
    assert {fam: list(runs) for fam, runs in ctrls.items()} == {"pid": ["pid"], "kanayama": ["kanayama"]}
    assert ctrls["kanayama"]["kanayama"].g == cfg.baselines.kanayama
    for kind in ("learned", "baseline"):  # TD3_1 loads its models (and stage 03's choice), MPPI its GP
        with pytest.raises(FileNotFoundError, match="gp_models.pt|selection.json"):
            build_controllers(cfg, Paths(tmp_path), kinds=(kind,))


def test_a_new_baseline_is_one_registry_line(cfg, tmp_path, all_gps):
    """Registering a family is all it takes for the evaluation to run it (then it is removed again)."""
    from gptd3.evaluation import tracking
    from gptd3.gp import save_models

    save_models(all_gps, Paths(tmp_path).gp_models)  # GP-MPPI plans on them

    class Stop:
        name = "stop"

        def reset(self):
            pass

        def act(self, obs, info):
            return np.zeros(2)

    register(ControllerFamily("stop", "baseline", lambda c, p: {"stop": Stop()}))
    try:
        with pytest.raises(ValueError, match="registered twice"):
            register(ControllerFamily("stop", "baseline", lambda c, p: {}))
        ctrls = build_controllers(cfg, Paths(tmp_path), kinds=("baseline",))
        rows = tracking.evaluate(cfg, ctrls, None, backends=("nominal",), keep_traces=False)
        summary = tracking.summarise(rows)
        assert summary["stop"]["origin"]["nominal"]["settled_fraction"] == 0.0
        assert summary["kanayama"]["origin"]["nominal"]["settled_fraction"] == 1.0
    finally:
        CONTROLLERS.pop("stop")
