"""PID and Kanayama: arithmetic of the laws and closed-loop behaviour on the ideal robot."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.agents import parts
from gptd3.agents.trackers import CONTROLLERS, ControllerFamily, build_controllers, families, register
from gptd3.control.laws import PID, Kanayama
from gptd3.core.config import KanayamaConfig, PIDConfig
from gptd3.core.paths import Paths
from gptd3.evaluation.metrics import settling_step
from gptd3.evaluation.tracking_rollouts import rollout
from gptd3.robot.kinematics import mix, wheels_to_twist

GAINS = PIDConfig(kp=(2.0, 3.0), ki=(0.5, 0.25), kd=(0.3, 0.1))
"""Gains of our own for the PID facts below (not the paper's, which params.yaml holds)."""


def _raw(e_x=0.0, sum_x=0.0, delta_x=0.0, e_y=0.0, sum_y=0.0, delta_y=0.0) -> np.ndarray:
    """The raw TD3_1 inputs the PID reads: each channel's error, running sum and one-step change (m)."""
    return np.array([e_x, sum_x, delta_x, e_y, sum_y, delta_y])


def test_pid_terms_are_a_proportional_an_integral_and_a_derivative():
    """Hand-computed on a 0.2 s control period and an action range of 10: each term alone, on each channel."""
    pid = PID(GAINS, 10.0, 0.2)

    def act(**raw):
        return pid.act(None, {"raw_obs": _raw(**raw)})

    # proportional: 0.1 m ahead -> u_x = 2 * 0.1; 0.2 m to the right -> u_y = 3 * -0.2
    assert act(e_x=0.1) == pytest.approx([0.02, 0.0])
    assert act(e_y=-0.2) == pytest.approx([0.0, -0.06])
    # integral: 0.1 m held for 10 steps (2 s) sums to 1.0 m, its integral is 0.2 m s -> u_x = 0.5 * 0.2;
    # -0.04 m held for 25 steps (5 s) sums to -1.0 m, its integral is -0.2 m s -> u_y = 0.25 * -0.2
    assert act(sum_x=10 * 0.1) == pytest.approx([0.01, 0.0])
    assert act(sum_y=25 * -0.04) == pytest.approx([0.0, -0.005])
    # derivative: an error growing at 0.5 m/s changes by 0.1 m a step -> u_x = 0.3 * 0.5;
    # one shrinking at 0.2 m/s by -0.04 m a step -> u_y = 0.1 * -0.2
    assert act(delta_x=0.5 * 0.2) == pytest.approx([0.015, 0.0])
    assert act(delta_y=-0.2 * 0.2) == pytest.approx([0.0, -0.002])


def test_pid_is_linear_odd_and_clipped():
    """Below the clip the law is linear in its inputs, odd, and the x and y channels do not mix; beyond the
    action range it saturates at +-1."""
    pid = PID(GAINS, 10.0, 0.2)
    rng = np.random.default_rng(0)
    a, b = rng.uniform(-0.3, 0.3, (2, 6))

    def act(raw):
        return pid.act(None, {"raw_obs": raw})

    assert act(a + b) == pytest.approx(act(a) + act(b))
    assert act(-a) == pytest.approx(-act(a))
    x_only, y_only = a * [1, 1, 1, 0, 0, 0], a * [0, 0, 0, 1, 1, 1]
    assert act(x_only)[1] == 0.0 and act(y_only)[0] == 0.0
    assert act(_raw(e_x=100.0, e_y=-100.0)).tolist() == [1.0, -1.0]


def test_pid_from_config_reads_its_gains_range_and_period(cfg):
    raw = _raw(0.1, 2.0, 0.01, -0.05, -1.0, 0.002)
    explicit = PID(cfg.baselines.pid, cfg.stage1.action_range, cfg.scenario.control_dt_s)
    assert np.array_equal(parts.pid(cfg).act(None, {"raw_obs": raw}), explicit.act(None, {"raw_obs": raw}))


K_GAINS = KanayamaConfig(k_x=2.0, k_y=50.0, k_theta=10.0)
"""Kanayama gains of our own for the facts below."""


def _kanayama_twist(cfg, info: dict) -> tuple[float, float]:
    """The body twist (v, omega) that Kanayama's normalised action drives the robot at: scaled back by the
    action range, mixed into wheel commands as the environment does, then the differential-drive kinematics."""
    action_range = 100.0  # wide, so nothing here clips
    a = Kanayama(K_GAINS, cfg.robot, action_range).act(None, info)
    u_l, u_r = mix(a[0] * action_range, a[1] * action_range, np.inf)
    v, w = wheels_to_twist(u_l, u_r, cfg.robot)
    return float(v), float(w)


def _info(e_x=0.0, e_y=0.0, e_theta=0.0, v=0.2, omega=0.3) -> dict:
    return {"ref_e_x": e_x, "ref_e_y": e_y, "ref_e_theta": e_theta, "ref_v": v, "ref_omega": omega}


def test_kanayama_drives_the_hand_computed_twist(cfg):
    """K_x 2, K_y 50, K_th 10; reference at 0.2 m/s turning 0.3 rad/s, 0.05 m ahead, 0.01 m to the left and
    30 degrees off: v = 0.2 cos 30 + 2 * 0.05 = 0.1 sqrt(3) + 0.1, omega = 0.3 + 0.2 (50 * 0.01 + 10 * 0.5) = 1.4."""
    v, w = _kanayama_twist(cfg, _info(e_x=0.05, e_y=0.01, e_theta=np.pi / 6))
    assert (v, w) == pytest.approx((0.1 * np.sqrt(3) + 0.1, 1.4))


def test_kanayama_on_the_reference_drives_the_reference_twist(cfg):
    assert _kanayama_twist(cfg, _info(v=0.168, omega=0.21)) == pytest.approx((0.168, 0.21))


def test_kanayama_is_mirror_symmetric(cfg):
    """Mirroring the situation left-right (lateral error, heading error and reference turn negated) keeps the
    speed and negates the turn rate."""
    v, w = _kanayama_twist(cfg, _info(e_x=0.03, e_y=0.02, e_theta=0.4, omega=0.25))
    v_m, w_m = _kanayama_twist(cfg, _info(e_x=0.03, e_y=-0.02, e_theta=-0.4, omega=-0.25))
    assert v_m == pytest.approx(v) and w_m == pytest.approx(-w)


def test_kanayama_of_a_standing_reference_corrects_only_the_forward_error(cfg):
    """With v_r = 0 the lateral and heading terms vanish (they are scaled by v_r): v = K_x e_x, omega = omega_r."""
    assert _kanayama_twist(cfg, _info(e_x=0.05, e_y=0.3, e_theta=1.0, v=0.0, omega=0.1)) == pytest.approx((0.1, 0.1))


def test_kanayama_saturates_and_reads_its_config(cfg):
    k = parts.kanayama(cfg)
    far = _info(e_x=100.0, e_y=100.0)
    assert k.act(None, far).tolist() == [1.0, 1.0]
    explicit = Kanayama(cfg.baselines.kanayama, cfg.robot, cfg.stage1.action_range)
    near = _info(e_x=0.02, e_y=-0.01, e_theta=0.1, v=0.168, omega=0.21)
    assert np.array_equal(k.act(None, near), explicit.act(None, near))


def test_kanayama_tracks_the_ideal_robot(cfg):
    env = parts.tracking_env(
        cfg, parts.dynamics("nominal", cfg, ["follower_1"]), ["follower_1"], start=(0.0, 0.0, 0.0), record=True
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
    from gptd3.evaluation import tracking_rollouts as tracking
    from gptd3.models.gp import save_models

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
