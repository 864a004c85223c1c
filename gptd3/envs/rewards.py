"""Reward terms of the paper (eqs. 14-21), each a pure function, and the stage-1 dual-layer reward.

The extracted paper text lost signs and symbols; our readings (docs/method.md, "Reading the paper's formulas"):

* ``R_dPhi = k_d (e_d(k-1) - e_d(k))``: potential change, positive when the error shrinks (eq. 15).
* ``R_a = r1`` if the wheel-command norm ``>= u_min`` else ``penalty`` (eq. 16).
* ``R_dp = k_p (dp_follower - dp_target)``: distance the follower moved minus the distance the target
  moved during the step (eq. 17).
* ``R_dPhi_x = k_dx (|e_x(k-1)| - |e_x(k)|)``, same for y (eq. 19), robot-frame errors.
* ``R_theta = exp(-|theta| / (2 pi)) - 1`` with theta the heading error to the leader's heading (eq. 20).
* ``R1 = R_dPhi + R_a + R_dp`` when ``e_d > p_threshold``, ``R2 = R_dPhi_x + R_dPhi_y + R_theta`` otherwise.
  The regime is chosen from the error *before* the action, the order of the paper's Algorithm 1.
* Stage 2 (eq. 21): ``k_d2 (e_d(k-1) - e_d(k)) + k_c (e_c(k-1) - e_c(k))``.

Variants (``stage1.reward.variant``), all built from these terms:

* ``literal``: R1/R2 exactly as above. It does not train (docs/method.md): outside the threshold R_a
  and R_dp pay every step for driving fast anywhere, while inside only potential changes and a
  non-positive R_theta are paid, so circling outside the threshold earns more than arriving.
* ``dense``: ``literal`` plus one added term, ``-k_e * e_d(k)`` every step in both regimes. Potential
  changes telescope (their episode sum depends only on the first and last error), so they cannot say
  *when* to arrive or that staying close is worth anything; the dense term makes every step spent far from
  the target cost, which outweighs the per-step bonuses of R1 and makes arriving and staying optimal.
* ``distance``: ``-k_e * e_d(k)`` alone (the plain reference reward of the feasibility trial).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def potential_change(prev: np.ndarray, now: np.ndarray, k: float) -> np.ndarray:
    """``k * (prev - now)``: positive when the error shrinks (eqs. 15, 19, 21)."""
    return k * (np.asarray(prev) - np.asarray(now))


def action_reward(u_norm: np.ndarray, u_min: float, r1: float, penalty: float) -> np.ndarray:
    """``r1`` if the wheel-command norm reaches ``u_min``, else ``penalty`` (eq. 16)."""
    return np.where(np.asarray(u_norm) >= u_min, r1, penalty)


def progress_reward(dp_follower: np.ndarray, dp_target: np.ndarray, k_p: float) -> np.ndarray:
    """``k_p * (dp_follower - dp_target)``: out-running the target in the step (eq. 17)."""
    return k_p * (np.asarray(dp_follower) - np.asarray(dp_target))


def heading_reward(theta: np.ndarray) -> np.ndarray:
    """``exp(-|theta| / (2 pi)) - 1`` in [exp(-1/2) - 1, 0] for |theta| <= pi (eq. 20)."""
    return np.exp(-np.abs(np.asarray(theta)) / (2.0 * np.pi)) - 1.0


@dataclass(frozen=True)
class StepErrors:
    """What one control step changed, measured on the true poses.

    Attributes:
        e_d_prev, e_d: Distance to the target before / after the step (m).
        e_x_prev, e_y_prev, e_x, e_y: Robot-frame errors before / after (m).
        dp_follower, dp_target: Path length travelled in the step by the follower / the target (m).
        theta: Heading error to the leader's heading after the step (rad, wrapped).
        u_norm: Norm of the wheel command ``(u_l, u_r)`` (rad/s).
    """

    e_d_prev: float
    e_d: float
    e_x_prev: float
    e_y_prev: float
    e_x: float
    e_y: float
    dp_follower: float
    dp_target: float
    theta: float
    u_norm: float


def dual_layer_reward(s: StepErrors, rc) -> tuple[float, dict[str, float]]:
    """Stage-1 reward for one control step under ``rc`` (a :class:`~gptd3.core.config.RewardConfig`).

    Returns:
        ``(reward, terms)`` where ``terms`` names every contribution (zeros for the inactive regime).
    """
    terms = {"r_dphi": 0.0, "r_a": 0.0, "r_dp": 0.0, "r_dphi_x": 0.0, "r_dphi_y": 0.0, "r_theta": 0.0, "r_dense": 0.0}
    if rc.variant in ("literal", "dense"):
        if s.e_d_prev > rc.p_threshold_m:
            terms["r_dphi"] = float(potential_change(s.e_d_prev, s.e_d, rc.k_d))
            terms["r_a"] = float(action_reward(s.u_norm, rc.u_min_rad_s, rc.r1, rc.action_penalty))
            terms["r_dp"] = float(progress_reward(s.dp_follower, s.dp_target, rc.k_p))
        else:
            terms["r_dphi_x"] = float(potential_change(abs(s.e_x_prev), abs(s.e_x), rc.k_dx))
            terms["r_dphi_y"] = float(potential_change(abs(s.e_y_prev), abs(s.e_y), rc.k_dy))
            terms["r_theta"] = float(heading_reward(s.theta))
    if rc.variant in ("dense", "distance"):
        terms["r_dense"] = -rc.k_e * s.e_d
    return float(sum(terms.values())), terms


def dual_layer_reward_batch(s: dict[str, np.ndarray], rc) -> np.ndarray:
    """:func:`dual_layer_reward` of B control steps at once: ``s`` holds every :class:`StepErrors` field
    as an array ``(B,)``. The terms are the same functions, summed in the same order, so each entry
    equals the one-step result exactly. Returns the ``(B,)`` rewards."""
    zero = np.zeros_like(s["e_d"])
    terms = [zero] * 7  # r_dphi, r_a, r_dp, r_dphi_x, r_dphi_y, r_theta, r_dense (dual_layer_reward's order)
    if rc.variant in ("literal", "dense"):
        far = s["e_d_prev"] > rc.p_threshold_m
        terms[0] = np.where(far, potential_change(s["e_d_prev"], s["e_d"], rc.k_d), 0.0)
        terms[1] = np.where(far, action_reward(s["u_norm"], rc.u_min_rad_s, rc.r1, rc.action_penalty), 0.0)
        terms[2] = np.where(far, progress_reward(s["dp_follower"], s["dp_target"], rc.k_p), 0.0)
        near = ~far
        terms[3] = np.where(near, potential_change(np.abs(s["e_x_prev"]), np.abs(s["e_x"]), rc.k_dx), 0.0)
        terms[4] = np.where(near, potential_change(np.abs(s["e_y_prev"]), np.abs(s["e_y"]), rc.k_dy), 0.0)
        terms[5] = np.where(near, heading_reward(s["theta"]), 0.0)
    if rc.variant in ("dense", "distance"):
        terms[6] = -rc.k_e * s["e_d"]
    total = terms[0]
    for t in terms[1:]:
        total = total + t
    return total


def formation_reward(
    e_d_prev: np.ndarray, e_d: np.ndarray, e_c_prev: np.ndarray, e_c: np.ndarray, k_d2: float, k_c: float
) -> np.ndarray:
    """Stage-2 reward per follower (eq. 21): ``k_d2 * delta e_d + k_c * delta e_c`` (decreases are positive)."""
    return potential_change(e_d_prev, e_d, k_d2) + potential_change(e_c_prev, e_c, k_c)
