"""The training jobs of the pipeline: TD3_1 variants (stage 1) and the formation learners (stage 2).

A job's fingerprint (:attr:`gptd3.rl.train.TrainJob.fingerprint`) sees what the job reads: its
environment factory and validation score are ``functools.partial`` of functions below this layer over
exactly the config sections they read (:func:`gptd3.agents.parts.tracking_factories`,
:func:`~gptd3.agents.parts.formation_sections`), its TD3 settings and budget, the content digests of the
model files it builds on (its ``settings``), and the code it runs.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from pathlib import Path

from gptd3.agents.parts import formation_sections, tracking_factories
from gptd3.core.config import Config
from gptd3.core.io import read_json
from gptd3.core.paths import Paths
from gptd3.rl.adapters import make_formation_vec
from gptd3.rl.policies import DualPathTD3Policy
from gptd3.rl.saved import content_digest
from gptd3.rl.train import TrainJob

DYNAMICS_BACKENDS = {"mean": "gp", "posterior": "gp_posterior", "randomised": "gp_randomised"}
"""The backend each training-dynamics variant (``stage1.train_dynamics``) trains in."""

TRACKING_VARIANTS = {
    # variant: (training dynamics, or None for the selected one; reward variant or None for stage1.reward;
    #           residual on Kanayama; name prefix)
    "default": (None, None, False, "td3_1"),
    "residual": (None, None, True, "td3_residual"),
    "mean": ("mean", None, False, "td3_1_mean"),
    "posterior": ("posterior", None, False, "td3_1_posterior"),
    "randomised": ("randomised", None, False, "td3_1_randomised"),
    "residual_mean": ("mean", None, True, "td3_residual_mean"),
    "residual_posterior": ("posterior", None, True, "td3_residual_posterior"),
    "residual_randomised": ("randomised", None, True, "td3_residual_randomised"),
    "nominal": ("nominal", None, False, "td3_1_nominal"),
    "literal": ("mean", "literal", False, "td3_1_literal"),
}
"""TD3_1 variants: the default and the residual TD3_1 (each trained in the dynamics the validation set
chose for its family), the training-dynamics variants of both (the ablation table, and the candidates of
the choice), and the ablations of the evaluate stage's ablation table (all trained by stage 03)."""

VARIANT_OF = {"default": "", "residual": "residual_"}
"""The prefix of a selected family's training-dynamics variants in :data:`TRACKING_VARIANTS`."""

SELECTED = {"default": "td3_1", "residual": "td3_residual"}
"""The selection record (``selection.json``) of each selected family."""


def td3_1_path(paths: Paths, seed: int) -> Path:
    """The exported TD3_1 of a seed (stage 03)."""
    return paths.stage1_dir / f"td3_1_s{seed}.zip"


def selection_path(paths: Paths) -> Path:
    """Stage 03's choice of training dynamics for the default TD3_1 (written before it trains)."""
    return paths.stage1_dir / "selection.json"


def selected_dynamics(cfg: Config, paths: Paths, variant: str = "default") -> str:
    """The training dynamics of the default TD3_1 (``variant`` ``default``) or of the default residual
    TD3_1 (``residual``): ``stage1.train_dynamics`` or, for ``select``, what stage 03 chose on the
    validation set (:func:`selection_path`)."""
    if cfg.stage1.train_dynamics != "select":
        return cfg.stage1.train_dynamics
    f = selection_path(paths)
    if not f.is_file():
        raise FileNotFoundError(paths.missing(f, "train_stage1", "the selected training dynamics"))
    return read_json(f)[SELECTED[variant]]["chosen"]


def tracking_jobs(cfg: Config, paths: Paths, variant: str = "default") -> list[TrainJob]:
    """One TD3_1 training job per seed of ``variant`` (see :data:`TRACKING_VARIANTS`).

    The default trains in the selected dynamics (:func:`selected_dynamics`) with ``stage1.reward`` on
    ``stage1.seeds`` into ``models/stage1``; the residual TD3_1 (in its selected dynamics) and the
    dynamics variants of both train on ``stage1.variant_seeds`` (the variants into
    ``models/stage1/variants``); ``nominal`` trains in the
    nominal kinematic model and ``literal`` with the literal reward reading, on the ablation seeds, into
    ``models/stage1/ablations``.
    """
    s1 = cfg.stage1
    dynamics, reward_variant, residual, prefix = TRACKING_VARIANTS[variant]
    dynamics = dynamics or selected_dynamics(cfg, paths, variant)
    backend = DYNAMICS_BACKENDS.get(dynamics, dynamics)
    reward = None if reward_variant is None else s1.reward.model_copy(update={"variant": reward_variant})
    if variant == "default":
        seeds, out_dir = s1.seeds, paths.stage1_dir
    elif variant in ("nominal", "literal"):
        seeds, out_dir = getattr(cfg.evaluate.ablations, f"{variant}_seeds"), paths.stage1_dir / "ablations"
    else:
        seeds = s1.variant_seeds
        out_dir = paths.stage1_dir if variant == "residual" else paths.stage1_dir / "variants"
    gp_path = paths.gp_models if backend.startswith("gp") else None
    return td3_1_jobs(cfg, gp_path, dynamics, seeds, out_dir, paths.checkpoints, prefix, reward, residual)


def td3_1_jobs(
    cfg: Config,
    gp_path: Path | None,
    dynamics: str,
    seeds: Sequence[int],
    out_dir: Path,
    ckpt_dir: Path,
    prefix: str,
    reward=None,
    residual: bool = False,
    extra: dict | None = None,
) -> list[TrainJob]:
    """TD3_1 training jobs, one per seed, in the GPs of ``gp_path`` (None for the nominal model) with the
    training ``dynamics`` (a ``stage1.train_dynamics`` variant, or ``nominal``); ``extra`` settings join the
    fingerprint."""
    s1 = cfg.stage1
    backend = DYNAMICS_BACKENDS.get(dynamics, dynamics)
    gp_file = None if gp_path is None else str(gp_path)
    robots = tuple(s1.train_robots)
    factory, val = tracking_factories(cfg, gp_file, backend, robots, reward, residual)
    settings = {"train_dynamics": dynamics, "residual": residual}
    if gp_path is not None:
        settings["gp_models"] = content_digest(gp_path)
    settings |= extra or {}
    return [
        TrainJob(
            name=f"{prefix}_s{seed}",
            algo="td3",
            seed=seed,
            total_steps=s1.total_steps,
            checkpoint_every=s1.checkpoint_every,
            env_factory=factory,
            policy=DualPathTD3Policy,
            hp=s1.td3,
            out_dir=out_dir,
            ckpt_dir=ckpt_dir,
            settings=settings,
            validate=val if s1.validation_episodes > 0 else None,
            backend=cfg.rl.backend,
            batch_seeds=cfg.rl.batch_seeds,
            device=cfg.rl.device,
        )
        for seed in seeds
    ]


FORMATION_LEARNERS = {
    # method: (algo, adapter mode, builds on TD3_1, name prefix)
    "gptd3": ("td3", "compensation", True, "td3_2"),
    "gptd3_no_action": ("td3", "compensation_no_action", True, "td3_2_noact"),
    "ddpg": ("ddpg", "direct", False, "ddpg"),
    "td3": ("td3", "direct", False, "td3"),
}
"""How each learned formation method is trained (see :mod:`gptd3.rl.adapters` for the modes)."""


def formation_jobs(cfg: Config, paths: Paths, method: str, seeds: Sequence[int] | None = None) -> list[TrainJob]:
    """The training jobs of a learned formation method, one per seed.

    ``gptd3`` (TD3_2 on the frozen TD3_1 of the same seed) runs on ``stage2.seeds``, the from-scratch
    ``ddpg`` and ``td3`` on ``stage2.baseline_seeds`` and the ablation ``gptd3_no_action`` on
    ``evaluate.ablations.no_action_seeds``, unless ``seeds`` says otherwise.
    """
    s2 = cfg.stage2
    algo, mode, on_td3_1, prefix = FORMATION_LEARNERS[method]
    if seeds is None:
        seeds = {"gptd3": s2.seeds, "gptd3_no_action": cfg.evaluate.ablations.no_action_seeds}.get(
            method, s2.baseline_seeds
        )
    n = len(cfg.formation.slots_m)  # SB3 counts transitions: every formation step gives one per follower
    settings = {"gp_models": content_digest(paths.gp_models)}
    jobs = []
    for seed in seeds:
        t1 = td3_1_path(paths, seed) if on_td3_1 else None
        if t1 is not None and not t1.is_file():
            raise FileNotFoundError(paths.missing(t1, "train_stage1", f"TD3_1 of seed {seed}"))
        jobs.append(
            TrainJob(
                name=f"{prefix}_s{seed}",
                algo=algo,
                seed=seed,
                total_steps=s2.total_steps * n,
                checkpoint_every=s2.checkpoint_every * n,
                env_factory=functools.partial(
                    make_formation_vec,
                    *formation_sections(cfg),
                    str(paths.gp_models),
                    "gp",
                    mode,
                    str(t1) if t1 else None,
                ),
                policy="MlpPolicy",
                hp=s2.td3,
                out_dir=paths.stage2_dir,
                ckpt_dir=paths.checkpoints,
                settings=settings | ({"td3_1": content_digest(t1)} if t1 else {}),
                backend=cfg.rl.backend,
                batch_seeds=cfg.rl.batch_seeds,
                device=cfg.rl.device,
            )
        )
    return jobs
