"""Stage-1 controllers behind one interface, and the table of controller families.

Every controller maps what the environment shows it (the observation and the step ``info``) to a
normalised action in ``[-1, 1]^2``, i.e. ``(u_x, u_y) / action_range``, so that all of them share the
environment's scaling, mixing and wheel limits (the paper: "the control input signal's processing
remained consistent across both methods").

:data:`CONTROLLERS` is the one table of stage-1 controller families: every stage, figure and report
section that compares controllers reads it (or the metrics written from it). A family is a name, a
factory from the configuration and its kind:

* ``baseline``: a hand-written law or planner, one deterministic run (PID, Kanayama, GP-MPPI);
* ``learned``: trained by stage 03, one run per seed (TD3_1, whose training dynamics stage 03 selects,
  and the residual TD3_1 on Kanayama);
* ``variant``: trained by stage 03 for the ablation of the training dynamics (the paper's GP means,
  posterior function samples, randomised actuators and paths), evaluated in the stage-1 tables only;
* ``ablation``: trained by stage 03 for the evaluate stage's ablation table only (TD3_1 in the nominal
  model, with the literal reward).

Adding a baseline: a class here (``reset()`` and ``act(obs, info)`` are enough; evaluation runs such a
controller one copy per episode, and an ``act_batch`` of its own makes it decide for a whole batch at
once), its config block (a model in :mod:`gptd3.config` and its values in
params.yaml under ``baselines``) and one :func:`register` line.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, Protocol

import numpy as np

from gptd3.config import Config, KanayamaConfig, PIDConfig, RobotConfig
from gptd3.registry import Registry

if TYPE_CHECKING:
    from gptd3.paths import Paths
    from gptd3.rl.train import TrainJob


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


INFO_KEYS = ("ref_e_x", "ref_e_y", "ref_e_theta", "ref_v", "ref_omega")
"""The step-info entries a controller may read, besides ``raw_obs`` and ``robot``."""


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

    @classmethod
    def from_config(cls, cfg: Config) -> PID:
        return cls(cfg.baselines.pid, cfg.stage1.action_range, cfg.scenario.control_dt_s)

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

    @classmethod
    def from_config(cls, cfg: Config) -> Kanayama:
        return cls(cfg.baselines.kanayama, cfg.robot, cfg.stage1.action_range)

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

    def __init__(self, cfg: Config) -> None:
        self.base = Kanayama.from_config(cfg)
        self.bound = cfg.stage1.residual_bound

    def compose(self, info: dict, action: np.ndarray) -> np.ndarray:
        """One episode's applied action (the residual training environment)."""
        return self.compose_batch(stack_infos([info]), np.asarray(action, dtype=float).reshape(1, 2))[0]

    def compose_batch(self, info: dict, action: np.ndarray) -> np.ndarray:
        correction = self.bound * np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        return np.clip(self.base.act_batch(None, info) + correction, -1.0, 1.0)


class PolicyController(Batched):
    """A trained stable-baselines3 policy (deterministic) behind the controller interface.

    Decisions come from :class:`gptd3.rl.policies.NumpyActor`, the same actor network evaluated so
    that each row of a batch is computed exactly as alone (a batched torch product is not: its rows
    differ from the single-row result in the last bits)."""

    def __init__(self, model, name: str) -> None:
        from gptd3.rl.policies import NumpyActor

        self.model = model
        self.name = name
        self.actor = NumpyActor(model)

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.actor(obs)


class ResidualController(PolicyController):
    """A trained residual policy on top of Kanayama's law (see :class:`Residual`)."""

    def __init__(self, model, name: str, cfg: Config) -> None:
        super().__init__(model, name)
        self.residual = Residual(cfg)

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.residual.compose_batch(info, super().act_batch(obs, info))


# --------------------------------------------------------------------------------------------------
# The table of controller families
# --------------------------------------------------------------------------------------------------

Kind = Literal["baseline", "learned", "variant", "ablation"]


@dataclass(frozen=True)
class ControllerFamily:
    """One row of :data:`CONTROLLERS`.

    Attributes:
        name: Family name, the key of every metrics table (``pid``, ``td3_1``, ...).
        kind: ``baseline``, ``learned`` or ``ablation`` (see the module docstring).
        build: ``(cfg, paths) -> {run name: controller}``; learned families load their trained models.
        jobs: For learned and ablation families, ``(cfg, paths) -> [TrainJob]``, one per seed.
        description: One line for tables and legends.
    """

    name: str
    kind: Kind
    build: Callable[[Config, Paths], dict[str, Controller]]
    jobs: Callable[[Config, Paths], list[TrainJob]] | None = None
    description: str = ""


CONTROLLERS = Registry("controller family")
"""Every stage-1 controller family by name, in the order tables list them."""
register = CONTROLLERS.register
families = CONTROLLERS.of


def build_controllers(cfg: Config, paths: Paths, kinds: tuple[Kind, ...] = ("baseline", "learned")) -> dict:
    """``{family: {run name: controller}}`` for every registered family of ``kinds``."""
    return {f.name: f.build(cfg, paths) for f in families(*kinds)}


def _learned(
    jobs: Callable[[Config, Paths], list[TrainJob]], residual: bool = False
) -> Callable[[Config, Paths], dict[str, Controller]]:
    """The factory of a learned family: one :class:`PolicyController` (or :class:`ResidualController`)
    per trained job."""

    def build(cfg: Config, paths: Paths) -> dict[str, Controller]:
        from gptd3.rl.train import load_model

        if residual:
            return {j.name: ResidualController(load_model(j.model_path), j.name, cfg) for j in jobs(cfg, paths)}
        return {j.name: PolicyController(load_model(j.model_path), j.name) for j in jobs(cfg, paths)}

    return build


def _tracking_jobs(**variant) -> Callable[[Config, Paths], list[TrainJob]]:
    def jobs(cfg: Config, paths: Paths) -> list[TrainJob]:
        from gptd3.rl.jobs import tracking_jobs

        return tracking_jobs(cfg, paths, **variant)

    return jobs


register(
    ControllerFamily(
        "pid", "baseline", lambda cfg, paths: {"pid": PID.from_config(cfg)}, description="the paper's PID (paper gains)"
    )
)
register(
    ControllerFamily(
        "kanayama",
        "baseline",
        lambda cfg, paths: {"kanayama": Kanayama.from_config(cfg)},
        description="Kanayama tracking law (ours), same limits",
    )
)


def _mppi(cfg: Config, paths: Paths) -> dict[str, Controller]:
    from gptd3 import gp
    from gptd3.mppi import GPMPPI

    return {"mppi": GPMPPI(cfg, gp.FastGPPredictor(gp.load_models(paths.gp_models)))}


register(ControllerFamily("mppi", "baseline", _mppi, description="GP-MPPI: sampling MPC on the fitted GP, same limits"))
_td3_1 = _tracking_jobs()
register(
    ControllerFamily(
        "td3_1", "learned", _learned(_td3_1), _td3_1, description="TD3_1 trained in the GP models (one run per seed)"
    )
)
_residual = _tracking_jobs(variant="residual")
register(
    ControllerFamily(
        "td3_residual",
        "learned",
        _learned(_residual, residual=True),
        _residual,
        description="Kanayama + a bounded TD3 correction (residual RL), trained like TD3_1",
    )
)
for _v, _text in (
    ("mean", "trained in the GP posterior means (the paper)"),
    ("posterior", "trained in one GP posterior function per episode"),
    ("randomised", "trained in GP posterior functions, randomised actuators and paths"),
):
    _jobs = _tracking_jobs(variant=_v)
    register(ControllerFamily(f"td3_1_{_v}", "variant", _learned(_jobs), _jobs, description=f"TD3_1 {_text}"))
_nominal = _tracking_jobs(variant="nominal")
register(
    ControllerFamily(
        "td3_1_nominal",
        "ablation",
        _learned(_nominal),
        _nominal,
        description="TD3_1 trained in the nominal kinematic model (no GP)",
    )
)
_literal = _tracking_jobs(variant="literal")
register(
    ControllerFamily(
        "td3_1_literal",
        "ablation",
        _learned(_literal),
        _literal,
        description="TD3_1 trained with the literal reading of eqs. 14-20",
    )
)
