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
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from gptd3 import gp as gp_mod
from gptd3.config import Config
from gptd3.kinematics import mix
from gptd3.plant import TruePlant
from gptd3.scenario import Trajectory, stage1_target

ACTION_GRID = 161
"""Points per action channel of the grid that finds the top speed (a 0.5 rad/s spacing at +-40)."""


def top_speed(cfg: Config, twist: Callable[[np.ndarray], np.ndarray]) -> float:
    """The highest ``|v|`` (m/s) that ``twist`` (wheel commands ``(N, 2)`` -> ``(v, omega)`` ``(N, 2)``)
    gives over a grid of the controllers' action square ``(u_x, u_y) in [-A, A]^2``, mixed and clipped to
    the wheel limit as every controller's action is."""
    a = np.linspace(-cfg.stage1.action_range, cfg.stage1.action_range, ACTION_GRID)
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


def reachability(cfg: Config, predictor: gp_mod.FastGPPredictor) -> dict:
    """``evaluate.json``'s ``reachability`` section for ``stage1.eval_robot``: its top speed on its GP model
    (the GP backend) and in the true robot's steady state (the kinematic map of the plant's robots, which the
    physics reaches when a command is held), and per evaluated path the peak target speed and, for each of
    the two top speeds, the outrun bound and the time the target outruns the robot."""
    robot = cfg.stage1.eval_robot
    idx = predictor.index([robot])
    true = TruePlant(cfg, [robot])
    speeds = {
        "gp": top_speed(cfg, lambda u: predictor.mean(u, np.repeat(idx, len(u)))),
        "true_steady_state": top_speed(cfg, lambda u: np.stack(true.twist(u, np.zeros(len(u), dtype=int)), -1)),
    }
    per_path = {}
    for p in dict.fromkeys((cfg.scenario.path, *cfg.evaluate.paths)):
        target = stage1_target(cfg, p)
        per_path[p] = {"peak_speed_m_s": float(target.speed.max()), **{k: outrun(target, v) for k, v in speeds.items()}}
    return {
        "robot": robot,
        "action_range": cfg.stage1.action_range,
        "settle_tol_m": cfg.scenario.settle_tol_m,
        "top_speed_m_s": speeds,
        "paths": per_path,
    }
