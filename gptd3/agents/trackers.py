"""The learned stage-1 controllers and the table of controller families.

Every controller maps what the environment shows it (the observation and the step ``info``) to a
normalised action in ``[-1, 1]^2`` (see :mod:`gptd3.control.laws`, which holds the interface and the hand-written
laws). This module sits above the planners and the RL code: it loads trained policies
(:class:`PolicyController`, :class:`ResidualController`) and names every family's factory and training
jobs, so that nothing below it (the environments, the training code whose source makes the checkpoint
fingerprints) depends on the list of baselines.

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

Adding a baseline: a class in :mod:`gptd3.control.laws` (or a planner module of its own, as :mod:`gptd3.control.mppi`;
``reset()`` and ``act(obs, info)`` are enough; evaluation runs such a controller one copy per episode,
and an ``act_batch`` of its own makes it decide for a whole batch at once), its config block (a model in
:mod:`gptd3.core.config` and its values in params.yaml under ``baselines``) and one :func:`register` line.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gptd3.agents import parts
from gptd3.agents.jobs import tracking_jobs
from gptd3.control.laws import Batched, Controller
from gptd3.core.config import Config
from gptd3.core.paths import Paths
from gptd3.core.registry import Registry
from gptd3.models import gp
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.policies import NumpyActor
from gptd3.rl.saved import load_model
from gptd3.rl.train import TrainJob


class PolicyController(Batched):
    """A trained stable-baselines3 policy (deterministic) behind the controller interface.

    Decisions come from :class:`gptd3.rl.policies.NumpyActor`, the same actor network evaluated so
    that each row of a batch is computed exactly as alone (a batched torch product is not: its rows
    differ from the single-row result in the last bits)."""

    def __init__(self, model, name: str) -> None:
        self.model = model
        self.name = name
        self.actor = NumpyActor(model)

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.actor(obs)


class ResidualController(PolicyController):
    """A trained residual policy on top of Kanayama's law (see :class:`Residual`)."""

    def __init__(self, model, name: str, cfg: Config) -> None:
        super().__init__(model, name)
        self.residual = parts.residual(cfg)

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
        if residual:
            return {j.name: ResidualController(load_model(j.model_path), j.name, cfg) for j in jobs(cfg, paths)}
        return {j.name: PolicyController(load_model(j.model_path), j.name) for j in jobs(cfg, paths)}

    return build


def _tracking_jobs(**variant) -> Callable[[Config, Paths], list[TrainJob]]:
    def jobs(cfg: Config, paths: Paths) -> list[TrainJob]:
        return tracking_jobs(cfg, paths, **variant)

    return jobs


register(
    ControllerFamily(
        "pid", "baseline", lambda cfg, paths: {"pid": parts.pid(cfg)}, description="the paper's PID (paper gains)"
    )
)
register(
    ControllerFamily(
        "kanayama",
        "baseline",
        lambda cfg, paths: {"kanayama": parts.kanayama(cfg)},
        description="Kanayama tracking law (ours), same limits",
    )
)


def _mppi(cfg: Config, paths: Paths) -> dict[str, Controller]:
    return {"mppi": parts.mppi(cfg, FastGPPredictor(gp.load_models(paths.gp_models)))}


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
_DYNAMICS_TEXT = (
    ("mean", "trained in the GP posterior means (the paper)"),
    ("posterior", "trained in one GP posterior function per episode"),
    ("randomised", "trained in GP posterior functions, randomised actuators and paths"),
)
for _v, _text in _DYNAMICS_TEXT:
    _jobs = _tracking_jobs(variant=_v)
    register(ControllerFamily(f"td3_1_{_v}", "variant", _learned(_jobs), _jobs, description=f"TD3_1 {_text}"))
for _v, _text in _DYNAMICS_TEXT:
    _jobs = _tracking_jobs(variant=f"residual_{_v}")
    register(
        ControllerFamily(
            f"td3_residual_{_v}",
            "variant",
            _learned(_jobs, residual=True),
            _jobs,
            description=f"residual TD3_1 {_text}",
        )
    )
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
