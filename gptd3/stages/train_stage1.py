"""Stage 03 ``train_stage1``: TD3_1 trained in the GP virtual environment, PID and Kanayama baselines,
evaluation from both test starts on both backends, recordings, figures and ``stage1.json``."""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from gptd3 import gp as gp_mod
from gptd3.config import Config, RewardConfig, save_resolved
from gptd3.control import PID, Kanayama, PolicyController
from gptd3.envs.dynamics import make_dynamics
from gptd3.envs.tracking import TrackingEnv, make_tracking_env, validation_return
from gptd3.evaluation import median_or_none, rollout, tracking_metrics
from gptd3.figures.common import plot_learning_curves, save_figure
from gptd3.figures.tracking import plot_fig7
from gptd3.io import read_json, write_json
from gptd3.paths import Paths
from gptd3.recording import RECORD_STRIDE_DEFAULT, Recording, color_of
from gptd3.rl.policies import DualPathTD3Policy
from gptd3.rl.train import TrainJob, config_digest, content_digest, load_model, run_jobs
from gptd3.scenario import settling_bound_steps, stage1_target
from gptd3.stages.common import StageResult, write_curves_csv

log = logging.getLogger(__name__)
STARTS = ("origin", "untrained")
# the settings a TD3_1 training run depends on (beyond seed, steps, hyperparameters and the GP file)
TRAINING_KEYS = (
    "robot",
    "scenario",
    "stage1.train_robots",
    "stage1.action_range",
    "stage1.observation",
    "stage1.train_starts",
    "stage1.reward",
)
BACKENDS = ("gp", "plant")


def stage1_jobs(
    cfg: Config,
    paths: Paths,
    backend: str = "gp",
    prefix: str = "td3_1",
    out_dir: Path | None = None,
    seeds: Sequence[int] | None = None,
    reward: RewardConfig | None = None,
) -> list[TrainJob]:
    """One TD3_1 training job per seed (backend ``gp``; ``nominal`` for the no-GP ablation)."""
    s1 = cfg.stage1
    gp_path = str(paths.gp_models) if backend == "gp" else None
    factory = functools.partial(make_tracking_env, cfg, gp_path, backend, tuple(s1.train_robots), reward)
    val = (
        functools.partial(validation_return, cfg, gp_path, backend, tuple(s1.train_robots), reward)
        if s1.validation_episodes > 0
        else None
    )
    extra = config_digest(cfg, TRAINING_KEYS) + (content_digest(paths.gp_models) if backend == "gp" else backend)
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
            out_dir=out_dir or paths.stage1_dir,
            ckpt_dir=paths.checkpoints,
            fingerprint_extra=extra,
            validate=val,
        )
        for seed in (seeds if seeds is not None else s1.seeds)
    ]


def controllers(cfg: Config, models: dict[str, object]) -> dict[str, object]:
    """PID, Kanayama and one TD3_1 per trained seed, behind the common controller interface."""
    s1 = cfg.stage1
    out = {
        "pid": PID(cfg.baselines.pid, s1.action_range, cfg.scenario.control_dt_s),
        "kanayama": Kanayama(cfg.baselines.kanayama, cfg.robot, s1.action_range),
    }
    out.update({name: PolicyController(m, name) for name, m in models.items()})
    return out


def evaluate(
    cfg: Config,
    ctrls: dict[str, object],
    predictor: gp_mod.FastGPPredictor,
    starts: Sequence[str] = STARTS,
    backends: Sequence[str] = BACKENDS,
    path: str | None = None,
    plant_kw: dict | None = None,
) -> list[dict]:
    """Every controller from every start on every backend. Returns one row per episode.

    Deterministic environments (``gp``) run one episode; the noisy plant runs
    ``stage1.eval_plant_episodes`` noise realisations (seeds 1000, 1001, ...).
    """
    robot = cfg.stage1.eval_robot
    rows = []
    for backend in backends:
        dyn = make_dynamics(backend, cfg, [robot], predictor, **(plant_kw or {}))
        n_eps = 1 if backend != "plant" else cfg.stage1.eval_plant_episodes
        for start in starts:
            pose = cfg.scenario.starts[start] if isinstance(start, str) else start
            env = TrackingEnv(cfg, dyn, [robot], path=path, start=pose, record=True)
            for name, ctrl in ctrls.items():
                for ep in range(n_eps):
                    episode = rollout(env, ctrl, seed=1000 + ep)
                    m = tracking_metrics(episode, cfg.scenario.settle_tol_m, cfg.scenario.dt_s)
                    rows.append(
                        {
                            "controller": name,
                            "start": start,
                            "backend": backend,
                            "episode": ep,
                            **m,
                            "trace": episode.arrays,
                        }
                    )
    return rows


def controller_family(name: str) -> str:
    """``td3_1_s3`` -> ``td3_1``; baselines map to themselves."""
    return name.rsplit("_s", 1)[0] if "_s" in name and name.rsplit("_s", 1)[1].isdigit() else name


def summarise(rows: list[dict]) -> dict:
    """``{family: {start: {backend: {...}}}}`` in the shape of ``stage1.json``."""
    out: dict = {}
    df = pd.DataFrame([{k: v for k, v in r.items() if k != "trace"} for r in rows])
    df["family"] = df["controller"].map(controller_family)
    for (fam, start, backend), g in df.groupby(["family", "start", "backend"], sort=False):
        steps = [None if pd.isna(v) else int(v) for v in g["settling_step"]]
        rmse = [None if pd.isna(v) else float(v) for v in g["rmse"]]
        out.setdefault(fam, {}).setdefault(start, {})[backend] = {
            "settling_step_median": median_or_none(steps),
            "settled_fraction": float(np.mean([s is not None for s in steps])),
            "settling_steps": steps,
            "iae_median": float(np.median(g["iae"])),
            "rmse_median": median_or_none(rmse),
            "reward_median": float(np.median(g["reward"])),
            "final_error_median": float(np.median(g["final_error"])),
            "runs": [str(c) for c in g["controller"]],
        }
    return out


def record(rows: list[dict], cfg: Config, path: Path, name: str = "stage1") -> None:
    """All evaluated episodes into one ``.rrd``: a 2-D view per (start, backend) + error and reward series."""
    leader = stage1_target(cfg)
    k = np.arange(0, leader.steps + 1, RECORD_STRIDE_DEFAULT)
    views, seen = [], set()
    with Recording(path, name) as rec:
        rec.path_strip("world/leader/path", leader.pos, color_of("leader"))
        rec.trajectory("world/leader", k, leader.pose[k], color_of("leader"), label="leader (= target)")
        for r in rows:
            if r["episode"] != 0:
                continue  # one noise realisation per controller is enough to look at
            run = f"{r['start']}/{r['backend']}"
            tr = r["trace"]
            ent = f"{run}/{r['controller']}"
            color = color_of(r["controller"])
            rec.trajectory(f"world/{ent}/{cfg.stage1.eval_robot}", k, tr["pose"][k], color, label=r["controller"])
            rec.scalars(f"metrics/error/{ent}", k, tr["e_d"][k], color, name=f"{r['controller']} {run}")
            kc = np.arange(1, len(tr["reward"]) + 1) * cfg.scenario.control_every
            rec.scalars(f"metrics/reward/{ent}", kc, tr["reward"], color, name=f"{r['controller']} {run}")
            if run not in seen:
                seen.add(run)
                rec.points(f"world/{run}/target", k, leader.pos[k], color_of("target"), radius=0.006)
                views.append((run, ["world/leader/**", f"world/{run}/**"]))
        rec.blueprint(
            views, [("position error e_d (m)", "metrics/error"), ("reward per control step", "metrics/reward")]
        )


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train every TD3_1 seed (resuming from checkpoints), evaluate all controllers, write the outputs."""
    t0 = time.perf_counter()
    s1 = cfg.stage1
    models_gp = gp_mod.load_models(paths.gp_models)
    predictor = gp_mod.FastGPPredictor(models_gp)
    jobs = stage1_jobs(cfg, paths)
    train_summary = run_jobs(jobs, s1.workers, desc="TD3_1 seeds")
    t_train = time.perf_counter() - t0
    save_resolved(cfg, paths.stage1_dir / "config.json")
    policies = {j.name: load_model(j.model_path) for j in jobs}

    rows = evaluate(cfg, controllers(cfg, policies), predictor)
    summary = summarise(rows)
    target = stage1_target(cfg)
    bounds = {s: settling_bound_steps(target, cfg.scenario.starts[s], cfg.robot.v_max_m_s) for s in STARTS}
    metrics = {
        "bound_steps": bounds,
        **summary,
        "profile": cfg.profile,
        "seeds": list(s1.seeds),
        "total_steps": s1.total_steps,
        "reward_variant": s1.reward.variant,
        "training": train_summary,
        "train_seconds": round(t_train, 1),
    }
    curves = {j.name: read_json(j.curve_path) for j in jobs}
    write_curves_csv(curves, paths.reports / "plots" / "stage1_curves.csv")
    figures = {
        "stage1_fig7": plot_fig7(rows, cfg, bounds, backend="gp"),
        "stage1_fig7_plant": plot_fig7(rows, cfg, bounds, backend="plant"),
        "stage1_learning_curves": plot_learning_curves(
            {"TD3_1 (GP env)": curves}, f"TD3_1 episode return over {len(curves)} seeds ({cfg.profile} profile)"
        ),
    }
    for name, fig in figures.items():
        save_figure(fig, paths.figure(name))
    record(rows, cfg, paths.recordings / "stage1.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_json(paths.metric("stage1"), metrics)
    table = pd.DataFrame(
        [
            {"controller": fam, "start": st, "backend": be, **{k: v for k, v in d.items() if k not in ("runs",)}}
            for fam, per in summary.items()
            for st, per_b in per.items()
            for be, d in per_b.items()
        ]
    )
    return StageResult(metrics, {"summary": table}, figures, metrics["wall_seconds"])
