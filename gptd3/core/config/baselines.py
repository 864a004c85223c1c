"""Section ``baselines``: the classical controllers (PID, Kanayama, GP-MPPI)."""

from __future__ import annotations

from gptd3.core.config.base import Int, Num, Pair, Section


class PIDConfig(Section):
    """The paper's PID on robot-frame errors (paper 5.3); sums and changes per control step."""

    kp: Pair
    """Proportional gains (x, y)."""
    ki: Pair
    """Gains on the running sums (x, y)."""
    kd: Pair
    """Gains on the one-step changes (x, y)."""


class KanayamaConfig(Section):
    """Kanayama et al. (1990) tracking law: v = v_r cos e_th + K_x e_x, w = w_r + v_r (K_y e_y + K_th sin e_th)."""

    k_x: Num(gt=0)
    """Forward gain (1/s)."""
    k_y: Num(gt=0)
    """Lateral gain (1/m^2)."""
    k_theta: Num(gt=0)
    """Heading gain (1/m)."""


class MPPIConfig(Section):
    """GP-MPPI (:mod:`gptd3.control.mppi`): sampling-based MPC on the GP of the robot it drives."""

    horizon_steps: Int(gt=0)
    """Planning horizon in control steps (0.2 s each)."""
    samples: Int(gt=0)
    """Action sequences sampled per decision."""
    temperature: Num(gt=0)
    """MPPI temperature lambda (cost units): lower = follow the best samples more greedily."""
    position_scale_m: Num(gt=0)
    """The running cost is (distance to the target / this)^2 per control step."""
    noise_std_rad_s: Num(gt=0)
    """Std of the sampling noise on each of u_x, u_y (rad/s)."""
    variance_weight: Num(ge=0)
    """Weight of the GP posterior variance of (v, omega) in the running cost (0 = off)."""
    seed: Int(ge=0)
    """Seed of the sampling noise (reset at every episode)."""


class BaselinesConfig(Section):
    """Classical controllers, with the same observation-to-wheel path and limits as the policies. One block
    per controller of the registry in :mod:`gptd3.agents.trackers` that is not learned."""

    pid: PIDConfig
    """Paper PID."""
    kanayama: KanayamaConfig
    """Kanayama tracking law."""
    mppi: MPPIConfig
    """GP-MPPI."""
