"""Formation policies behind one protocol, and the table of formation methods (stage 2).

A :class:`FormationPolicy` maps the formation environment's per-follower observations and infos to its
normalised actions. Three kinds cover every method:

* :class:`LearnedFormationPolicy` without a model: TD3_1 alone on each slot (no correction);
* :class:`LearnedFormationPolicy` with an SB3 model: TD3_2's correction on TD3_1 (GPTD3), or DDPG / TD3
  acting directly, through the same :class:`~gptd3.rl.adapters.FollowerView` they were trained with;
* :class:`ClassicalFormationLaw`: Kanayama's law on each slot with a consensus correction.

:data:`METHODS` is the one table of formation methods; evaluation, figures and the report read it or the
metrics written from it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np

from gptd3.agents import parts
from gptd3.agents.jobs import FORMATION_LEARNERS, formation_jobs, td3_1_path
from gptd3.core.config import Config
from gptd3.core.paths import Paths
from gptd3.core.registry import Registry
from gptd3.envs.formation import FormationEnv
from gptd3.rl.adapters import FollowerView, FrozenActor


class FormationPolicy(Protocol):
    """One action per follower and control step."""

    def reset(self) -> None: ...

    def act(self, obs: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, np.ndarray]:
        """Per-follower normalised actions ``(2,)`` for :meth:`FormationEnv.step`."""
        ...


class LearnedFormationPolicy:
    """A stable-baselines3 policy seen through a follower view; ``model=None`` adds no correction (TD3_1
    alone in the compensation modes).

    Args:
        view: A :class:`~gptd3.rl.adapters.FollowerView` on the environment the policy will act in.
        model: The SB3 model, or None.
    """

    def __init__(self, view, model=None) -> None:
        self.view = view
        self.model = model

    def reset(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, np.ndarray]:
        x = self.view.convert(obs)
        a = np.zeros((len(x), 2)) if self.model is None else self.model.predict(x, deterministic=True)[0]
        u = self.view.env_actions(a)
        return {ag: u[i] for i, ag in enumerate(self.view.agents)}


class ClassicalFormationLaw:
    """Kanayama's law on each follower's slot, the slot target moved by ``stage2.consensus_gain`` times
    the consensus direction (where the other followers say this one should be)."""

    def __init__(self, cfg: Config, env: FormationEnv) -> None:
        self.law = parts.kanayama(cfg)
        self.consensus_gain = cfg.stage2.consensus_gain
        self.range_1, self.range = cfg.stage1.action_range, env.action_range
        self.agents = list(env.possible_agents)

    def reset(self) -> None:
        pass

    def act(self, obs: dict[str, np.ndarray], infos: dict[str, dict]) -> dict[str, np.ndarray]:
        actions = {}
        for a in self.agents:
            info = dict(infos[a])
            info["ref_e_x"] += self.consensus_gain * info["consensus_x"]
            info["ref_e_y"] += self.consensus_gain * info["consensus_y"]
            actions[a] = self.law.act(obs[a], info) * self.range_1 / self.range
        return actions


@dataclass(frozen=True)
class FormationRun:
    """One evaluated policy of a method (picklable, so evaluation can run it in a worker process).

    Attributes:
        method: Its method (a key of :data:`METHODS`).
        name: Run name, e.g. ``td3_2_s3``.
        seed: Training seed; runs of different methods with the same seed are paired.
        mode: Adapter mode (:data:`gptd3.rl.adapters.MODES`), or ``classical``.
        td3_1: The frozen TD3_1 it builds on, or None.
        model: Its own SB3 model, or None.
        algo: ``td3`` or ``ddpg`` (how to load ``model``).
    """

    method: str
    name: str
    seed: int
    mode: str
    td3_1: str | None = None
    model: str | None = None
    algo: str = "td3"


def make_policy(cfg: Config, env: FormationEnv, run: FormationRun, load: Callable[[str, str], object]):
    """The policy of ``run`` acting in ``env``; ``load(path, algo)`` returns SB3 models (a cache)."""
    if run.mode == "classical":
        return ClassicalFormationLaw(cfg, env)
    td3_1 = FrozenActor(load(run.td3_1, "td3")) if run.td3_1 else None
    model = load(run.model, run.algo) if run.model else None
    return LearnedFormationPolicy(FollowerView(env, run.mode, td3_1), model)


Kind = Literal["baseline", "learned", "ablation"]


@dataclass(frozen=True)
class FormationMethod:
    """One row of :data:`METHODS`.

    Attributes:
        name: Method name, the key of every stage-2 metrics table.
        kind: ``baseline`` (nothing trained in stage 04), ``learned`` (trained in stage 04) or
            ``ablation`` (trained in stage 04 for the evaluate stage's ablation table only).
        runs: ``(cfg, paths) -> [FormationRun]``.
        improves_on: The method its paired per-seed improvement is measured against, if any.
        robustness: Whether the robustness sweeps evaluate it.
        description: One line for tables and legends.
    """

    name: str
    kind: Kind
    runs: Callable[[Config, Paths], list[FormationRun]]
    improves_on: str | None = None
    robustness: bool = False
    description: str = ""


METHODS = Registry("formation method")
"""Every formation method by name, in the order tables list them."""
register = METHODS.register
methods = METHODS.of


def method_runs(cfg: Config, paths: Paths, kinds: tuple[Kind, ...] = ("baseline", "learned")) -> list[FormationRun]:
    """Every run of every method of ``kinds``."""
    return [r for m in methods(*kinds) for r in m.runs(cfg, paths)]


def _td3_1_alone(cfg: Config, paths: Paths) -> list[FormationRun]:
    return [
        FormationRun("td3_1", f"td3_1_s{s}", s, "compensation", str(td3_1_path(paths, s))) for s in cfg.stage2.seeds
    ]


def _learned(method: str) -> Callable[[Config, Paths], list[FormationRun]]:
    def runs(cfg: Config, paths: Paths) -> list[FormationRun]:
        algo, mode, on_td3_1, _ = FORMATION_LEARNERS[method]
        return [
            FormationRun(
                method,
                j.name,
                j.seed,
                mode,
                str(td3_1_path(paths, j.seed)) if on_td3_1 else None,
                str(j.model_path),
                algo,
            )
            for j in formation_jobs(cfg, paths, method)
        ]

    return runs


register(
    FormationMethod(
        "td3_1", "baseline", _td3_1_alone, robustness=True, description="TD3_1 alone on each slot (no correction)"
    )
)
register(
    FormationMethod(
        "gptd3",
        "learned",
        _learned("gptd3"),
        improves_on="td3_1",
        robustness=True,
        description="GPTD3: TD3_2's correction on the frozen TD3_1 of the same seed",
    )
)
register(FormationMethod("ddpg", "learned", _learned("ddpg"), description="DDPG trained on the formation directly"))
register(FormationMethod("td3", "learned", _learned("td3"), description="TD3 trained on the formation directly"))
register(
    FormationMethod(
        "classical",
        "baseline",
        lambda cfg, paths: [FormationRun("classical", "classical", 0, "classical")],
        robustness=True,
        description="Kanayama on each slot with a consensus correction",
    )
)
register(
    FormationMethod(
        "gptd3_no_action",
        "ablation",
        _learned("gptd3_no_action"),
        improves_on="td3_1",
        description="TD3_2 without the TD3_1 action in its input",
    )
)


def learned_jobs(cfg: Config, paths: Paths, kind: Kind) -> dict[str, list]:
    """``{method: its training jobs}`` for every method of ``kind`` that is trained."""
    return {m.name: formation_jobs(cfg, paths, m.name) for m in methods(kind) if m.name in FORMATION_LEARNERS}
