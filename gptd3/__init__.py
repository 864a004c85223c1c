"""gptd3: reference open implementation of GPTD3 (Zhang et al., J. Sens. Actuator Netw. 2025, 14(3), 51).

Gaussian-process dynamics models of differential-drive robots, a single-robot TD3 tracking policy trained
in them (stage 1) and a shared TD3 compensation policy for leader-follower formations (stage 2).

The folders are the layers, listed in :data:`LAYERS` from the bottom up; a module imports only from its own
layer or the ones below (``tests/test_layers.py`` checks it). The modules directly in ``gptd3/`` are the
entry points people run or import (``python -m gptd3.run``, ``gptd3.explore``, ``make sweep``, ``make bench``,
``make scratch``, ``make review-shots``) and sit above every layer.
"""

__version__ = "0.1.0"

LAYERS: tuple[tuple[str, ...], ...] = (
    ("core",),  # configuration, paths, atomic files, numerical pins, progress, the code fingerprints
    ("robot",),  # kinematics, the MuJoCo plant, the stage-01 data protocol, the leader's paths
    ("models", "viz"),  # the GP models; the palette, Rerun recordings and figures
    ("control",),  # PID, Kanayama, the residual composition, GP-MPPI
    ("envs",),  # the tracking and formation environments, their dynamics backends and rewards
    ("rl",),  # TD3 training: policies, learners, jobs with fingerprints, the job runner
    # The layers above read the whole configuration; those below take the sections they read.
    ("agents", "evaluation"),  # the components built from the config (the data rig, plants, environments,
    # the tables of controller families and formation methods, training jobs); rollouts, metrics, validation,
    # robustness, adaptation
    ("report",),  # claims, findings, the rendered documents, the headline
    ("stages", "tools"),  # one module per pipeline stage; command-line tools over run roots
)
"""The subpackages by layer, bottom first (folders in one tuple share a layer)."""
