"""Pure stage-1 control laws behind one interface: no learned policy, no table, nothing above the
configuration.

Every controller maps what the environment shows it (the observation and the step ``info``) to a
normalised action in ``[-1, 1]^2``, i.e. ``(u_x, u_y) / action_range``, so that all of them share the
environment's scaling, mixing and wheel limits (the paper: "the control input signal's processing
remained consistent across both methods").

This module sits below the environments: the residual training environment is given a :class:`Residual`
(Kanayama's law plus a bounded correction) built from it, and the planners (:mod:`gptd3.control.mppi`) and the
learned controllers and the table of controller families (:mod:`gptd3.agents.trackers`) build on its
:class:`Batched`. Nothing here imports an environment, a planner or the RL code, so editing those never
moves what a module importing only the laws runs.
"""

from __future__ import annotations

import copy
from typing import Protocol

import numpy as np

from gptd3.core.config import KanayamaConfig, PIDConfig, RobotConfig


class Controller(Protocol):
    """A feedback law: ``reset`` at the start of an episode (or of a batch of ``n`` episodes run in
    lockstep), then one ``act`` per control step (``act_batch`` for the batch)."""

    name: str

    def reset(self, n: int = 1) -> None: ...

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        """Normalised action ``(2,)``."""
        ...

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        """``(B, 6)`` observations and a batch info (:func:`stack_infos`) -> ``(B, 2)`` actions."""
        ...


INFO_KEYS = ("ref_e_x", "ref_e_y", "ref_e_theta", "ref_v", "ref_omega", "v_meas", "omega_meas")
"""The step-info entries a controller may read, besides ``raw_obs`` and ``robot`` (``v_meas``,
``omega_meas``: the robot's twist measured over the last control period)."""


def stack_infos(infos) -> dict:
    """Step infos of B episodes -> one batch info: every :data:`INFO_KEYS` entry an array ``(B,)``,
    ``raw_obs`` ``(B, 6)`` and ``robot`` a tuple of names (the entries the infos have)."""
    first = infos[0]
    out = {k: np.array([i[k] for i in infos], dtype=float) for k in INFO_KEYS if k in first}
    if "raw_obs" in first:
        out["raw_obs"] = np.stack([np.asarray(i["raw_obs"], dtype=float) for i in infos])
    if "robot" in first:
        out["robot"] = tuple(i["robot"] for i in infos)
    return out


def unstack_info(info: dict, i: int) -> dict:
    """Episode ``i``'s step info from a batch info (the inverse of :func:`stack_infos`)."""
    return {k: v[i] for k, v in info.items()}


def batched(controller) -> Batched:
    """``controller`` itself if it decides for a batch (``act_batch``), else :class:`PerEpisode` of it."""
    return controller if hasattr(controller, "act_batch") else PerEpisode(controller)


class Batched:
    """Base of the controllers: one episode is a batch of one, so ``act`` and ``act_batch`` are the same
    computation and a batched evaluation gives every episode exactly what it gets alone."""

    name = ""

    def reset(self, n: int = 1) -> None:
        pass

    def act(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.act_batch(np.asarray(obs)[None], stack_infos([info]))[0]

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        raise NotImplementedError


class PerEpisode(Batched):
    """A controller with only ``reset()`` and ``act(obs, info)`` (say, a new baseline's first draft) run
    on a batch: one copy per episode, each reset and called as alone."""

    def __init__(self, controller) -> None:
        self.controller = controller
        self.name = getattr(controller, "name", "")
        self.copies: list = []

    def reset(self, n: int = 1) -> None:
        self.copies = [copy.deepcopy(self.controller) for _ in range(n)]
        for c in self.copies:
            c.reset()

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return np.stack([c.act(obs[i], unstack_info(info, i)) for i, c in enumerate(self.copies)])


class PID(Batched):
    """The paper's PID on robot-frame errors (paper 5.3), x and y channels independent.

    ``u_x = Kp_x e_x + Ki_x int(e_x) dt + Kd_x d(e_x)/dt`` and the same for y, computed from the raw
    TD3_1 inputs (the same numbers TD3_1 sees, before normalisation): the integral is the running sum
    times the control period, the derivative the one-step change over it. Gains are in continuous-time
    units (our reading: with per-step sums the paper gains wind up and the loop oscillates). Outputs are
    clipped to the TD3_1 action range. (The integral lives in the environment's running sums, so the law
    itself keeps no state.)
    """

    name = "pid"

    def __init__(self, gains: PIDConfig, action_range: float, control_dt_s: float) -> None:
        dt = control_dt_s
        self.k = np.array(
            [gains.kp[0], gains.ki[0] * dt, gains.kd[0] / dt, gains.kp[1], gains.ki[1] * dt, gains.kd[1] / dt]
        )
        self.action_range = action_range

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        t = self.k * info["raw_obs"]
        u = np.stack([t[:, 0] + t[:, 1] + t[:, 2], t[:, 3] + t[:, 4] + t[:, 5]], axis=-1)
        return np.clip(u / self.action_range, -1.0, 1.0)


class Kanayama(Batched):
    """Kanayama et al. (1990) trajectory-tracking law, converted to the (u_x, u_y) channels.

    ``v = v_r cos(e_th) + K_x e_x`` and ``omega = omega_r + v_r (K_y e_y + K_th sin(e_th))`` with
    (e_x, e_y) the reference in the robot frame, e_th the reference heading minus the robot heading and
    (v_r, omega_r) the reference's speed and turn rate. Then ``u_x = v / r`` and
    ``u_y = omega L / (2 r)`` (so that ``u_r - u_l = omega L / r``).

    Gains (``baselines.kanayama``) are ours, for Khepera scale, picked from a small grid (K_x in 1..8,
    K_y in 10..300, K_th in 5..50) by median settling step over the four followers' GP models and both
    test starts: K_y = 100 /m^2 gives a lateral natural frequency v_r sqrt(K_y) = 1.7 rad/s at the path
    speed v_r = 0.168 m/s, K_th = 2 sqrt(K_y) = 20 /m critical damping, K_x = 4 /s a forward time
    constant of 0.25 s.
    """

    name = "kanayama"

    def __init__(self, gains: KanayamaConfig, robot: RobotConfig, action_range: float) -> None:
        self.g = gains
        self.r = robot.wheel_radius_m
        self.half_axle = robot.axle_length_m / 2.0
        self.action_range = action_range

    def act_batch(self, obs: np.ndarray | None, info: dict) -> np.ndarray:
        ex, ey, eth = info["ref_e_x"], info["ref_e_y"], info["ref_e_theta"]
        vr, wr = info["ref_v"], info["ref_omega"]
        v = vr * np.cos(eth) + self.g.k_x * ex
        w = wr + vr * (self.g.k_y * ey + self.g.k_theta * np.sin(eth))
        u = np.stack([v / self.r, w * self.half_axle / self.r], axis=-1)
        return np.clip(u / self.action_range, -1.0, 1.0)


class Residual:
    """Residual reinforcement learning on Kanayama's law (Johannink et al. 2019; Silver et al. 2018): the
    applied action is Kanayama's plus a learned correction of at most ``bound`` of the action range per
    channel, ``clip(a_K + bound * clip(a, -1, 1), -1, 1)``, so the limits are those of every controller."""

    def __init__(self, base: Kanayama, bound: float) -> None:
        self.base = base
        self.bound = bound

    def compose(self, info: dict, action: np.ndarray) -> np.ndarray:
        """One episode's applied action (the residual training environment)."""
        return self.compose_batch(stack_infos([info]), np.asarray(action, dtype=float).reshape(1, 2))[0]

    def compose_batch(self, info: dict, action: np.ndarray) -> np.ndarray:
        correction = self.bound * np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return np.clip(self.base.act_batch(None, info) + correction, -1.0, 1.0)
