"""Sections ``formation`` and ``stage2``: the follower formation and TD3_2's training (with the
from-scratch baselines).
"""

from __future__ import annotations

from pydantic import Field, model_validator

from gptd3.core.config.base import EvalOnly, Int, Num, Pair, Pose, Section, Seeds, Workers, _cross
from gptd3.core.config.learner import TD3Config


class FormationConfig(Section):
    """The four-follower formation (paper 5.4) and its V slots behind the leader (see docs/method.md)."""

    slots_m: dict[str, Pair] = Field(min_length=2)
    """Follower name -> its slot in the leader frame (x forward, y left), m. The names are robots."""
    starts: dict[str, Pose]
    """Follower name -> start pose (x m, y m, theta rad), paper 5.4."""
    neighbour_scale_m: Num(gt=0)
    """Neighbour positions in the follower's frame are divided by this in observations (m)."""

    @model_validator(mode="after")
    def _same_followers(self) -> FormationConfig:
        if set(self.starts) != set(self.slots_m):
            raise _cross(
                "starts", f"the same followers as formation.slots_m ({', '.join(self.slots_m)})", ", ".join(self.starts)
            )
        return self


class Stage2Config(Section):
    """Stage 04: TD3_2 compensation shared by the followers, and the joint-training baselines."""

    seeds: Seeds = EvalOnly()
    """One TD3_2 per seed; TD3_2 seed s is trained on top of TD3_1 seed s (so these are stage-1 seeds)."""
    baseline_seeds: Seeds = EvalOnly()
    """Seeds of the DDPG and TD3 trained from scratch on the formation task."""
    total_steps: Int(gt=0)
    """Formation-environment control steps per training run (each gives one transition per follower)."""
    checkpoint_every: Int(gt=0)
    """Steps between resumable checkpoints (a multiple of the episode length)."""
    workers: Workers = EvalOnly()
    """Parallel training processes: ``auto`` or a number."""
    action_range: Num(gt=0)
    """TD3_2 correction range per channel (paper 4.3: 2.5 rad/s), added to TD3_1's action."""
    k_d2: Num(ge=0)
    """Weight of the leader-centric error change in the reward (paper 5.4: 50)."""
    k_c: Num(ge=0)
    """Weight of the follower-centric (consensus) error change (paper 5.4: 1)."""
    train_start_jitter_m: Num(ge=0)
    """Training starts are the paper's, each moved uniformly by up to this in x and y (m)."""
    train_start_jitter_rad: Num(ge=0)
    """... and turned by up to this (rad). Evaluation uses the exact starts."""
    eval_plant_episodes: Int(gt=0) = EvalOnly()
    """Noise realisations per run on the plant backend (the same ones for every method: paired)."""
    consensus_gain: Num(ge=0) = EvalOnly()
    """Classical formation law: weight of the consensus correction on e_c (dimensionless)."""
    td3: TD3Config
    """Learner settings for TD3_2 and the from-scratch TD3/DDPG baselines. As in SB3, buffer_size and
    learning_starts count transitions (one per follower per step); train_freq counts formation steps."""
