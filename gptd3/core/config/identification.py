"""Sections ``data`` and ``gp``: the sensor data of stage 01 and the GP fitted to each robot's data in stage 02
(the identification of each robot's dynamics).
"""

from __future__ import annotations

from typing import Literal

from gptd3.core.config.base import Flag, Int, Name, Num, Section


class DataConfig(Section):
    """Stage 01: sensor-data synthesis."""

    seed: Int(ge=0)
    """Seed of the sample generator (commands and noise)."""
    n_samples: Int(gt=0)
    """Training samples per robot (paper 5.2: 200)."""
    command_limit_rad_s: Num(gt=0)
    """Wheel commands are drawn uniform in [-limit, limit]^2 (rad/s)."""
    hold_s: Num(gt=0)
    """Each command is held this long while the pose integrates the noiseless truth (s)."""
    test_grid_n: Int(ge=16)
    """Held-out noise-free test set: the centres of an n x n grid over the command square (n >= 16, so at
    least 256 points; the default's 40 gives 1600, the smoke profile's 16 only checks the code path)."""


class GPConfig(Section):
    """Stage 02: batch-independent two-output GP per robot (paper eqs. 8-13)."""

    seed: Int(ge=0)
    """Seed for torch during fitting."""
    iterations: Int(gt=0)
    """Adam steps maximising the exact marginal log-likelihood."""
    learning_rate: Num(gt=0)
    """Adam learning rate."""
    ard: Flag
    """One RBF length scale per input (u_l, u_r) when true, one shared when false."""
    noise_floor: Num(gt=0)
    """Lower bound of the (standardised) likelihood noise variance, for numerical safety."""
    figure_robot: Name
    """The robot whose GP surface is drawn in the paper's Fig. 6 analogue."""
    inputs: Literal["command", "command_and_twist"]
    """What the GP maps to (v, omega): ``command``, the wheel command (u_l, u_r) alone (the paper's), or
    ``command_and_twist``, the command and the twist measured on the hold before it (u_l, u_r, v_prev,
    omega_prev), for robots whose motors do not reach a command within one control period."""
