"""The TD3_1 ablations a sweep can train beside the paper's configuration (``make sweep ... --ablation``, issue 42):
what the actor sees and how it is built.

* ``paper``: the paper's six errors and its dual-path actor (x path on the x errors, y path on the y errors);
* ``observation``: the dual-path actor, each path also seeing the robot's heading error to the reference, its
  measured twist and the reference's velocity (:mod:`gptd3.envs.observations`), the feedforward Kanayama uses;
* ``mlp_actor``: one MLP of the same hidden sizes on the six errors, so u_x and u_y may depend on both axes;
* ``mlp_actor_observation``: one MLP on the extended observation (everything Kanayama's law reads);
* ``noise_0.3``: exploration noise 0.3 instead of the paper's 0.1 (``stage1.td3.action_noise_std``);
* ``dense_k_e_1`` / ``dense_k_e_4``: half and twice the dense reward term's weight (``stage1.reward.k_e``, 2).

The last three are config overrides (what ``--set`` would do), listed here so that one sweep compares every
candidate against one ``paper`` row. An ablation changes a job's environment factory, validation score, policy
class or config, so its fingerprint (and checkpoint) differs from the paper configuration's; the pipeline's
TD3_1 never uses this module.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Sequence
from typing import Any

import numpy as np
from stable_baselines3.td3.policies import TD3Policy

from gptd3.control.laws import Batched
from gptd3.envs.observations import extend, extended_validation_return, make_extended_tracking_env
from gptd3.rl.train import TrainJob
from gptd3.rl.wide import WideDualPathTD3Policy, WideNumpyActor


@dataclasses.dataclass(frozen=True)
class Ablation:
    """One row of :data:`ABLATIONS`: whether the observation is extended and which actor."""

    name: str
    extended: bool
    actor: str  # "dual_path" or "mlp"
    description: str
    overrides: tuple[tuple[str, Any], ...] = ()
    """Config overrides (dotted ``params.yaml`` keys) the ablation trains with."""


ABLATIONS = {
    a.name: a
    for a in (
        Ablation("paper", False, "dual_path", "the paper's six errors, dual-path actor"),
        Ablation("observation", True, "dual_path", "dual-path actor, each path also sees heading, twist, reference"),
        Ablation("mlp_actor", False, "mlp", "one MLP actor on the six errors"),
        Ablation("mlp_actor_observation", True, "mlp", "one MLP actor on the six errors, heading, twist, reference"),
        Ablation("noise_0.3", False, "dual_path", "exploration noise 0.3", (("stage1.td3.action_noise_std", 0.3),)),
        Ablation("dense_k_e_1", False, "dual_path", "dense reward weight k_e = 1", (("stage1.reward.k_e", 1.0),)),
        Ablation("dense_k_e_4", False, "dual_path", "dense reward weight k_e = 4", (("stage1.reward.k_e", 4.0),)),
    )
}
"""The ablations by name (module docstring)."""


def ablation(name: str) -> Ablation:
    """The ablation called ``name``; a one-line error naming the known ones otherwise."""
    if name not in ABLATIONS:
        raise ValueError(f"--ablation {name!r}: expected one of {', '.join(ABLATIONS)}")
    return ABLATIONS[name]


def ablate(jobs: Sequence[TrainJob], ab: Ablation) -> list[TrainJob]:
    """TD3_1 jobs (as stage 03 builds them) with ``ab``'s observation and actor: the extended observation wraps
    the environment factory and the validation score with the same arguments, the actor is the policy class.
    ``paper`` returns the jobs unchanged; a config ablation's jobs (built from the config its
    :attr:`Ablation.overrides` changed, which the sweep applies) keep their factories and policy."""
    if ab.name == "paper":
        return list(jobs)
    out = []
    for j in jobs:
        env, val = j.env_factory, j.validate
        if ab.extended:
            env = functools.partial(make_extended_tracking_env, *env.args, **env.keywords)
            if val is not None:
                val = functools.partial(extended_validation_return, *val.args, **val.keywords)
        if ab.actor == "mlp":
            policy = TD3Policy  # SB3's MLP actor (net_arch pi = stage1.td3.actor_hidden) on every input
        else:
            policy = WideDualPathTD3Policy if ab.extended else j.policy
        out.append(
            dataclasses.replace(
                j, env_factory=env, validate=val, policy=policy, settings={**j.settings, "ablation": ab.name}
            )
        )
    return out


class AblationController(Batched):
    """A trained TD3_1 of an ablation behind the controller interface: the actor in NumPy
    (:class:`~gptd3.rl.wide.WideNumpyActor`), on the extended observation built from each step's
    information where the ablation extends it."""

    def __init__(self, model, name: str, ab: Ablation) -> None:
        self.model = model
        self.name = name
        self.extended = ab.extended
        self.actor = WideNumpyActor(model)

    def act_batch(self, obs: np.ndarray, info: dict) -> np.ndarray:
        return self.actor(extend(obs, info) if self.extended else obs)
