"""Can the evaluated robot keep up with each leader path? Its top speed within the action range, on the GP
model and on the true robot, and the error every controller must accept where a path outruns it.

A robot whose speed never exceeds ``v_max`` moves at most ``v_max (t1 - t0)`` between two times, so for
any controller the errors at the two ends of a window satisfy

    e(t0) + e(t1) >= |p(t1) - p(t0)| - v_max (t1 - t0)

with ``p`` the target. The largest right-hand side over every window of the episode, the *outrun bound*
B, is a property of the path and the robot alone: some error reaches at least B / 2 whatever the
controller does, and a controller that is on the target when that window opens ends it at least B behind.
A controller that only reacts to its current error (no preview of the path) is on the target when it
opens, so with B above the settling tolerance it cannot stay settled through the window.

A scenario (a path and a start) is *infeasible* for such controllers when B exceeds the settling
tolerance, or when the target is out of reach from the start at top speed until later than the last
step from which a run can still dwell inside the tolerance for ``scenario.settle_dwell_s``
(:func:`feasibility`). Settled fractions are judged on the feasible scenarios; the others are reported
apart, as neither a failure nor a success.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gptd3.agents.parts import kinematic_plant
from gptd3.core.config import Config, ScenarioConfig
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.kinematics import mix
from gptd3.robot.plant import NO_CHANGE
from gptd3.robot.scenario import Trajectory, settling_bound_steps, stage1_target

ACTION_GRID = 161
"""Points per action channel of the grid that finds the top speed (a 0.5 rad/s spacing at +-40)."""


def top_speed(cfg: Config, twist: Callable[[np.ndarray], np.ndarray], n: int = ACTION_GRID) -> float:
    """The highest ``|v|`` (m/s) that ``twist`` (wheel commands ``(N, 2)`` -> ``(v, omega)`` ``(N, 2)``)
    gives over an ``n x n`` grid of the controllers' action square ``(u_x, u_y) in [-A, A]^2``, mixed and
    clipped to the wheel limit as every controller's action is."""
    a = np.linspace(-cfg.stage1.action_range, cfg.stage1.action_range, n)
    ux, uy = np.meshgrid(a, a)
    u = mix(ux.ravel(), uy.ravel(), cfg.robot.wheel_limit_rad_s)
    return float(np.abs(twist(u)[:, 0]).max())


def outrun(target: Trajectory, v_max: float) -> dict[str, float]:
    """The outrun bound of ``target`` for a robot of top speed ``v_max`` (module docstring), and how long
    the target moves faster than that.

    Returns:
        ``{"lag_bound_m": B, "outrun_s": seconds with target speed > v_max}``.
    """
    pos, dt = target.pos, float(target.t[1] - target.t[0])
    best = 0.0
    for lag in range(1, len(pos)):
        gap = np.linalg.norm(pos[lag:] - pos[:-lag], axis=1).max() - v_max * lag * dt
        best = max(best, float(gap))
    return {"lag_bound_m": best, "outrun_s": float(np.sum(target.speed > v_max) * dt)}


def reachability(cfg: Config, predictor: FastGPPredictor) -> dict:
    """``evaluate.json``'s ``reachability`` section for ``stage1.eval_robot``: its top speed on its GP model
    (the GP backend) and in the true robot's steady state (the kinematic map of the plant's robots, which the
    physics reaches when a command is held), and per evaluated path the peak target speed and, for each of
    the two top speeds, the outrun bound and the time the target outruns the robot."""
    robot = cfg.stage1.eval_robot
    speeds = {"gp": gp_top_speed(cfg, predictor, robot), "true_steady_state": true_top_speed(cfg, robot)}
    per_path = {}
    for p in dict.fromkeys((cfg.scenario.path, *cfg.evaluate.paths)):
        target = stage1_target(cfg.scenario, p)
        per_path[p] = {"peak_speed_m_s": float(target.speed.max()), **{k: outrun(target, v) for k, v in speeds.items()}}
    return {
        "robot": robot,
        "action_range": cfg.stage1.action_range,
        "settle_tol_m": cfg.scenario.settle_tol_m,
        "top_speed_m_s": speeds,
        "paths": per_path,
    }


def feasibility(sc: ScenarioConfig, target: Trajectory, start, v_max: float, outrun_m: float | None = None) -> dict:
    """Whether a run from ``start`` after ``target`` can settle, for a robot of top speed ``v_max``
    (module docstring).

    Args:
        outrun_m: The target's outrun bound, when already computed (it depends on the path alone).

    Returns:
        ``{"top_speed_m_s", "outrun_m", "reach_bound_steps", "feasible", "why": []}``; ``reach_bound_steps``
        is the earliest step the robot can be on the target (:func:`~gptd3.robot.scenario.settling_bound_steps`),
        and ``why`` names what makes it infeasible (``outrun``, ``out of reach``).
    """
    b = outrun(target, v_max)["lag_bound_m"] if outrun_m is None else outrun_m
    reach = settling_bound_steps(target, start, v_max)
    latest = sc.episode_steps - sc.settle_dwell_steps  # the last step a run can settle from
    why = [w for w, bad in (("outrun", b > sc.settle_tol_m), ("out of reach", reach > latest)) if bad]
    return {
        "top_speed_m_s": float(v_max),
        "outrun_m": float(b),
        "reach_bound_steps": int(reach),
        "feasible": not why,
        "why": why,
    }


HELD_PERIODS = 100
"""At most this many control periods of a held command bring a state-aware GP to its steady twist."""


def held_twist(mean: Callable[[np.ndarray], np.ndarray], u: np.ndarray, twist_input: bool) -> np.ndarray:
    """The twist ``(N, 2)`` a GP gives commands ``u`` ``(N, 2)`` held from rest: ``mean`` (GP inputs
    ``(N, D)`` -> ``(N, 2)``) itself, or for a state-aware GP (``twist_input``) its fixed point, each
    period's twist the next one's input (iterated until it moves less than 1e-9, at most
    :data:`HELD_PERIODS` periods)."""
    if not twist_input:
        return mean(u)
    vw = np.zeros((len(u), 2))
    for _ in range(HELD_PERIODS):
        nxt = mean(np.concatenate([u, vw], axis=1))
        done = np.max(np.abs(nxt - vw)) < 1e-9
        vw = nxt
        if done:
            break
    return vw


def gp_top_speed(cfg: Config, predictor: FastGPPredictor, robot: str) -> float:
    """``robot``'s top speed on its GP model (posterior mean, a command held) within the action range."""
    idx = predictor.index([robot])
    twist_input = predictor.n_inputs > 2
    return top_speed(cfg, lambda u: held_twist(lambda q: predictor.mean(q, np.repeat(idx, len(q))), u, twist_input))


def true_top_speed(cfg: Config, robot: str, change=None) -> float:
    """``robot``'s top speed on the true plant (its steady state, optionally under a plant ``change``)."""
    true = kinematic_plant(cfg, [robot], change or NO_CHANGE)
    return top_speed(cfg, lambda u: np.stack(true.twist(u, np.zeros(len(u), dtype=int)), -1))
