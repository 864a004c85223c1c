"""The learner: TD3 hyperparameters (``stage1.td3`` and ``stage2.td3``) and section ``rl``, the
implementation that trains every learned controller.
"""

from __future__ import annotations

from typing import Literal

from pydantic import model_validator

from gptd3.core.config.base import Int, List, Num, Section, _cross


class TD3Config(Section):
    """stable-baselines3 TD3 (or DDPG) hyperparameters."""

    learning_rate: Num(gt=0)
    """Adam learning rate of actor and critics."""
    buffer_size: Int(gt=0)
    """Replay buffer capacity (transitions)."""
    batch_size: Int(gt=0)
    """Minibatch size (at most buffer_size)."""
    gamma: Num(gt=0, le=1)
    """Discount factor per control step."""
    tau: Num(gt=0, le=1)
    """Polyak factor of the target networks."""
    learning_starts: Int(ge=0)
    """Transitions collected with random actions before learning."""
    action_noise_std: Num(ge=0)
    """Std of the Gaussian exploration noise, in normalised action units."""
    policy_delay: Int(gt=0)
    """Critic updates per actor update."""
    target_noise: Num(ge=0)
    """Target policy smoothing noise std."""
    target_noise_clip: Num(ge=0)
    """Target policy smoothing noise clip."""
    actor_hidden: List(Int(gt=0), "integers")
    """Hidden layer sizes of the actor (of each path, for the dual-path TD3_1 actor)."""
    critic_hidden: List(Int(gt=0), "integers")
    """Hidden layer sizes of each critic."""
    train_freq: Int(gt=0)
    """Environment steps between updates."""
    gradient_steps: Int(gt=0)
    """Gradient steps per update."""

    @model_validator(mode="after")
    def _batch_fits(self) -> TD3Config:
        if self.batch_size > self.buffer_size:
            raise _cross("batch_size", f"<= buffer_size ({self.buffer_size})", self.batch_size)
        return self


class RLConfig(Section):
    """The implementation of TD3 and DDPG that trains every learned controller (stages 03, 04 and adapt)."""

    backend: Literal["batched", "sb3"]
    """``batched``: the seed-batched learner (:mod:`gptd3.rl.batched`: a recipe's seeds train in lockstep in
    one process, their networks stacked; ``make bench`` measures its speed against SB3's); ``sb3``:
    stable-baselines3's own classes, one process per seed. Models of both are SB3 zips and load alike."""
    batch_seeds: Int(gt=0)
    """The most seeds of one recipe the batched learner trains in one process (a recipe's seeds are split into
    fewer batches than this allows only to keep every worker busy). A seed's result does not depend on it."""
    device: Literal["cpu", "cuda"]
    """Where the batched learner's networks, updates and Adam live: ``cpu`` (the committed run, bit-identical on
    every x86-64 machine) or ``cuda`` (a GPU, for many seeds at once; its results differ from the CPU's in the
    last bits, so a job's fingerprint holds it). The environments always step on the CPU."""
