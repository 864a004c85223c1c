"""Stage 04 ``train_stage2``: TD3_2 compensation shared by the followers on top of frozen TD3_1, DDPG and
TD3 trained from scratch on the formation task, a classical formation law, evaluation on both backends,
recordings, figures and ``stage2.json``."""

from __future__ import annotations

import functools
import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from gptd3 import gp as gp_mod
from gptd3.config import Config, save_resolved
from gptd3.control import Kanayama
from gptd3.envs.formation import FormationEnv
from gptd3.evaluation import bootstrap_ci
from gptd3.figures.common import CONTROLLER_COLORS, plot_learning_curves, save_figure
from gptd3.figures.formation import plot_fig8, plot_fig9
from gptd3.io import read_json, write_json
from gptd3.paths import Paths
from gptd3.recording import RECORD_STRIDE_DEFAULT, Recording, color_of
from gptd3.rl.adapters import FollowerVecEnv, FrozenActor, formation_dynamics, formation_env, make_formation_vec
from gptd3.rl.train import TrainJob, config_digest, content_digest, load_model, run_jobs
from gptd3.stages.common import StageResult, write_curves_csv

log = logging.getLogger(__name__)
BACKENDS = ("gp", "plant")
K_EARLY = 960  # the paper's "before k = 960"
METHODS = ("td3_1", "gptd3", "ddpg", "td3", "classical")
# the settings a stage-2 training run depends on (beyond seed, steps, hyperparameters and model files)
TRAINING_KEYS = (
    "robot",
    "scenario",
    "stage1.action_range",
    "stage1.observation",
    "formation",
    "stage2.action_range",
    "stage2.k_d2",
    "stage2.k_c",
    "stage2.train_start_jitter_m",
    "stage2.train_start_jitter_rad",
)


def td3_1_path(paths: Paths, seed: int) -> Path:
    return paths.stage1_dir / f"td3_1_s{seed}.zip"


def stage2_jobs(
    cfg: Config,
    paths: Paths,
    mode: str = "compensation",
    prefix: str = "td3_2",
    out_dir: Path | None = None,
    with_baselines: bool = True,
    seeds: Sequence[int] | None = None,
) -> list[TrainJob]:
    """TD3_2 jobs (one per stage-2 seed, on TD3_1 of the same seed) and the from-scratch baselines."""
    s2 = cfg.stage2
    gp_path = str(paths.gp_models)
    gp_hash = config_digest(cfg, TRAINING_KEYS) + content_digest(paths.gp_models)
    # SB3 counts transitions: every formation step gives one per follower
    n = len(cfg.formation.slots_m)
    total, every = s2.total_steps * n, s2.checkpoint_every * n

    def job(name: str, algo: str, seed: int, factory, extra: str) -> TrainJob:
        return TrainJob(
            name=name,
            algo=algo,
            seed=seed,
            total_steps=total,
            checkpoint_every=every,
            env_factory=factory,
            policy="MlpPolicy",
            hp=s2.td3,
            out_dir=out_dir or paths.stage2_dir,
            ckpt_dir=paths.checkpoints,
            fingerprint_extra=extra,
        )

    jobs = []
    for seed in s2.seeds if seeds is None else seeds:
        t1 = td3_1_path(paths, seed)
        if not t1.is_file():
            raise FileNotFoundError(f"{t1}: TD3_1 of seed {seed} not found (run stage 03: `dvc repro train_stage1`)")
        factory = functools.partial(make_formation_vec, cfg, gp_path, "gp", mode, str(t1))
        jobs.append(job(f"{prefix}_s{seed}", "td3", seed, factory, gp_hash + content_digest(t1)))
    if with_baselines:
        direct = functools.partial(make_formation_vec, cfg, gp_path, "gp", "direct", None)
        jobs += [
            job(f"{algo}_s{seed}", algo, seed, direct, gp_hash)
            for algo in ("ddpg", "td3")
            for seed in s2.baseline_seeds
        ]
    return jobs


# --------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------


def rollout_vec(venv: FollowerVecEnv, act: Callable[[np.ndarray], np.ndarray], seed: int) -> dict[str, np.ndarray]:
    """One formation episode through the adapter; returns the trace arrays (env must record)."""
    venv.seed(seed)
    obs = venv.reset()
    trace = venv.env.trace
    done = False
    while not done:
        obs, _, dones, _ = venv.step(act(obs))
        done = bool(dones.all())
    return trace.arrays(venv.env)


def rollout_classical(env: FormationEnv, cfg: Config, seed: int) -> dict[str, np.ndarray]:
    """The classical formation law: Kanayama on each slot, target moved by a consensus correction."""
    law = Kanayama(cfg.baselines.kanayama, cfg.robot, cfg.stage1.action_range)
    g = cfg.stage2.consensus_gain
    obs, infos = env.reset(seed=seed)
    trace = env.trace
    while env.agents:
        actions = {}
        for a in env.possible_agents:
            info = dict(infos[a])
            info["ref_e_x"] += g * info["consensus_x"]
            info["ref_e_y"] += g * info["consensus_y"]
            actions[a] = law.act(obs[a], info) * cfg.stage1.action_range / env.action_range
        obs, _, _, _, infos = env.step(actions)
    return trace.arrays(env)


def episode_metrics(arr: dict[str, np.ndarray], cfg: Config) -> dict:
    """Per-follower and whole-formation metrics of one episode (whole episode and k <= 960)."""
    ce = cfg.scenario.control_every
    n_early_ctrl = K_EARLY // ce
    rew = arr["reward"]  # (C, N)
    names = list(cfg.formation.slots_m)
    per = {
        a: {
            "total_reward": float(rew[:, i].sum()),
            "total_reward_k960": float(rew[:n_early_ctrl, i].sum()),
            "mean_e_d": float(arr["e_d"][:, i].mean()),
            "mean_e_c": float(arr["e_c"][:, i].mean()),
            "mean_e_d_k960": float(arr["e_d"][: K_EARLY + 1, i].mean()),
            "mean_e_c_k960": float(arr["e_c"][: K_EARLY + 1, i].mean()),
            "final_e_d": float(arr["e_d"][-1, i]),
        }
        for i, a in enumerate(names)
    }
    return {
        "total_reward": float(rew.sum()),
        "total_reward_k960": float(rew[:n_early_ctrl].sum()),
        "mean_e_d": float(arr["e_d"].mean()),
        "mean_e_c": float(arr["e_c"].mean()),
        "mean_e_d_k960": float(arr["e_d"][: K_EARLY + 1].mean()),
        "mean_e_c_k960": float(arr["e_c"][: K_EARLY + 1].mean()),
        "final_e_d": float(arr["e_d"][-1].mean()),
        "per_follower": per,
    }


Run = tuple[str, str, str | None, int, str | None]
"""(run name, adapter mode, TD3_1 model path or None, seed, model path or None)."""


def evaluate(
    cfg: Config,
    paths: Paths,
    runs: dict[str, list[Run]],
    backends: Sequence[str] = BACKENDS,
    plant_kw: dict | None = None,
    keep_traces: bool = True,
) -> list[dict]:
    """Evaluate methods; ``runs`` maps a method to its runs (``td3_1`` runs have no model: zero correction;
    ``classical`` runs the formation law). Returns one row per (method, run, backend, episode) with the
    metrics and, if ``keep_traces``, the trace arrays."""
    rows = []
    gp_path = str(paths.gp_models)
    models: dict[str, object] = {}  # each TD3_1 serves a td3_1 run and a gptd3 run: load it once

    def model(path: str, algo: str = "td3"):
        if path not in models:
            models[path] = load_model(path, algo)
        return models[path]

    for backend in backends:
        n_eps = 1 if backend == "gp" else cfg.stage2.eval_plant_episodes
        names = list(cfg.formation.slots_m)
        predictor = gp_mod.FastGPPredictor(gp_mod.load_models(gp_path), names) if backend == "gp" else None
        dyn = formation_dynamics(cfg, backend, predictor, plant_kw)
        for method, items in runs.items():
            for run_name, mode, t1, seed, model_path in items:
                env = formation_env(cfg, dyn, train=False, record=True)
                if method == "classical":
                    episodes = [rollout_classical(env, cfg, 2000 + ep) for ep in range(n_eps)]
                else:
                    venv = FollowerVecEnv(env, mode, FrozenActor(model(t1)) if t1 else None)
                    if method == "td3_1":

                        def act(obs, n=venv.num_envs):
                            return np.zeros((n, 2))  # TD3_1 alone: no correction
                    else:
                        policy = model(model_path, "ddpg" if method == "ddpg" else "td3")

                        def act(obs, policy=policy):
                            return policy.predict(obs, deterministic=True)[0]

                    episodes = [rollout_vec(venv, act, 2000 + ep) for ep in range(n_eps)]
                for ep, arr in enumerate(episodes):
                    rows.append(
                        {
                            "method": method,
                            "run": run_name,
                            "seed": seed,
                            "backend": backend,
                            "episode": ep,
                            **episode_metrics(arr, cfg),
                            "trace": arr if keep_traces else None,
                        }
                    )
    return rows


def _mean_over_episodes(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in rows]))


def runs_of(rows: list[dict]) -> dict:
    """Rows grouped by (method, backend, run)."""
    per_run: dict = {}
    for r in rows:
        per_run.setdefault((r["method"], r["backend"], r["run"]), []).append(r)
    return per_run


def summarise(rows: list[dict], cfg: Config) -> dict:
    """``stage2.json``: per method and backend, and the paired per-seed improvement of GPTD3 over TD3_1."""
    out: dict = {}
    keys = ("total_reward", "total_reward_k960", "mean_e_d", "mean_e_c", "mean_e_d_k960", "mean_e_c_k960", "final_e_d")
    per_run = runs_of(rows)
    for (method, backend, run), rs in per_run.items():
        d = out.setdefault(method, {}).setdefault(
            backend, {"runs": [], "seeds": [], **{k: [] for k in keys}, "per_follower_runs": []}
        )
        d["runs"].append(run)
        d["seeds"].append(rs[0]["seed"])
        for k in keys:
            d[k].append(_mean_over_episodes(rs, k))
        d["per_follower_runs"].append(
            {
                a: {k: float(np.mean([x["per_follower"][a][k] for x in rs])) for k in rs[0]["per_follower"][a]}
                for a in rs[0]["per_follower"]
            }
        )
    for per_b in out.values():
        for d in per_b.values():
            runs = d.pop("per_follower_runs")
            d["per_follower"] = {
                a: {k: float(np.median([r[a][k] for r in runs])) for k in runs[0][a]}
                | {"total_reward_runs": [r[a]["total_reward"] for r in runs]}
                for a in runs[0]
            }
            d["total_reward_median"] = float(np.median(d["total_reward"]))
            for k in keys[1:]:
                d[k] = float(np.median(d[k]))
            d["n_runs"] = len(d["runs"])
    out["improvement"] = {b: imp for b in BACKENDS if (imp := improvement_over(per_run, "gptd3", b))}
    return out


def improvement_over(per_run: dict, method: str, backend: str, base: str = "td3_1") -> dict | None:
    """Paired per-seed improvement of ``method`` over ``base`` on ``backend`` with bootstrap 95 % CIs.

    ``per_run`` maps (method, backend, run) to that run's episode rows; seeds pair the runs (TD3_2 seed s
    runs on TD3_1 seed s, and both face the same noise realisations).
    """
    keys = ("total_reward", "total_reward_k960", "mean_e_c", "mean_e_c_k960")
    by_seed: dict = {}
    for (m, b, _run), rs in per_run.items():
        if b == backend and m in (method, base):
            by_seed.setdefault(rs[0]["seed"], {})[m] = {k: _mean_over_episodes(rs, k) for k in keys}
    seeds = sorted(s for s, v in by_seed.items() if len(v) == 2)
    if not seeds:
        return None
    new = [by_seed[s][method] for s in seeds]
    old = [by_seed[s][base] for s in seeds]
    dr = [n["total_reward"] - o["total_reward"] for n, o in zip(new, old, strict=True)]
    pct = [100 * (o["mean_e_c"] - n["mean_e_c"]) / o["mean_e_c"] for n, o in zip(new, old, strict=True)]
    pct960 = [
        100 * (o["mean_e_c_k960"] - n["mean_e_c_k960"]) / o["mean_e_c_k960"] for n, o in zip(new, old, strict=True)
    ]
    gain960 = [
        100 * (n["total_reward_k960"] - o["total_reward_k960"]) / abs(o["total_reward_k960"])
        for n, o in zip(new, old, strict=True)
    ]
    return {
        "seeds": seeds,
        "total_reward_delta": dr,
        "total_reward_delta_median": float(np.median(dr)),
        "total_reward_delta_ci95": bootstrap_ci(dr),
        "e_c_reduction_pct": pct,
        "e_c_reduction_pct_median": float(np.median(pct)),
        "e_c_reduction_pct_ci95": bootstrap_ci(pct),
        "e_c_k960_reduction_pct_median": float(np.median(pct960)),
        "e_c_k960_reduction_pct_ci95": bootstrap_ci(pct960),
        "reward_k960_gain_pct": gain960,
        "reward_k960_gain_pct_median": float(np.median(gain960)),
        "reward_k960_gain_pct_ci95": bootstrap_ci(gain960),
    }


def record(rows: list[dict], cfg: Config, path: Path, name: str = "stage2") -> None:
    """The first seed of every method on both backends: leader, followers, slot targets, links, series."""
    leader_pos = rows[0]["trace"]["leader"]
    k = np.arange(0, len(leader_pos), RECORD_STRIDE_DEFAULT)
    names = list(cfg.formation.slots_m)
    ce = cfg.scenario.control_every
    shown: dict = {}
    for r in rows:
        key = (r["method"], r["backend"])
        if r["episode"] == 0 and key not in shown:
            shown[key] = r
    heading = np.unwrap(np.arctan2(*np.gradient(leader_pos, axis=0)[:, ::-1].T))
    views = []
    pairs = [(i, j) for i in range(len(names)) for j in range(i + 1, len(names))]
    with Recording(path, name) as rec:
        rec.path_strip("world/leader/path", leader_pos, color_of("leader"))
        rec.trajectory("world/leader", k, np.column_stack([leader_pos, heading])[k], color_of("leader"), label="leader")
        for (method, backend), r in shown.items():
            tr = r["trace"]
            run = f"{backend}/{method}"
            for i, a in enumerate(names):
                c = color_of(a)
                rec.trajectory(f"world/{run}/{a}", k, tr["pose"][k, i], c, label=a)
                rec.points(f"world/{run}/{a}/target", k, tr["target"][k, i], (*c, 120), radius=0.007)
                rec.scalars(f"metrics/e_d/{run}/{a}", k, tr["e_d"][k, i], c, name=f"{a} {run}")
                rec.scalars(f"metrics/e_c/{run}/{a}", k, tr["e_c"][k, i], c, name=f"{a} {run}")
                kc = np.arange(1, len(tr["reward"]) + 1) * ce
                rec.scalars(f"metrics/reward/{run}/{a}", kc, tr["reward"][:, i], c, name=f"{a} {run}")
            segs = np.stack(
                [np.stack([tr["pose"][k][:, i, :2], tr["pose"][k][:, j, :2]], axis=1) for i, j in pairs], axis=1
            )
            rec.links(f"world/{run}/links", k, segs)
            views.append((f"{method} ({backend}, {r['run']})", ["world/leader/**", f"world/{run}/**"]))
        rec.blueprint(
            views,
            [
                ("leader-centric error e_d (m)", "metrics/e_d"),
                ("follower-centric error e_c (m)", "metrics/e_c"),
                ("reward per control step", "metrics/reward"),
            ],
        )


def method_runs(cfg: Config, paths: Paths) -> dict[str, list[Run]]:
    """Every evaluated run: TD3_1 alone and TD3_1 + TD3_2 per seed, the baselines per seed, classical."""
    s2 = cfg.stage2
    d = paths.stage2_dir
    return {
        "td3_1": [(f"td3_1_s{s}", "compensation", str(td3_1_path(paths, s)), s, None) for s in s2.seeds],
        "gptd3": [
            (f"td3_2_s{s}", "compensation", str(td3_1_path(paths, s)), s, str(d / f"td3_2_s{s}.zip")) for s in s2.seeds
        ],
        "ddpg": [(f"ddpg_s{s}", "direct", None, s, str(d / f"ddpg_s{s}.zip")) for s in s2.baseline_seeds],
        "td3": [(f"td3_s{s}", "direct", None, s, str(d / f"td3_s{s}.zip")) for s in s2.baseline_seeds],
        "classical": [("classical", "classical", None, 0, None)],
    }


def run(cfg: Config, paths: Paths) -> StageResult:
    """Train TD3_2 (every seed) and the baselines, evaluate all methods, write the outputs."""
    t0 = time.perf_counter()
    s2 = cfg.stage2
    jobs = stage2_jobs(cfg, paths)
    train_summary = run_jobs(jobs, s2.workers, desc="TD3_2 + DDPG/TD3 baselines")
    t_train = time.perf_counter() - t0
    save_resolved(cfg, paths.stage2_dir / "config.json")
    rows = evaluate(cfg, paths, method_runs(cfg, paths))
    metrics = summarise(rows, cfg)
    metrics.update(
        profile=cfg.profile,
        seeds=list(s2.seeds),
        baseline_seeds=list(s2.baseline_seeds),
        total_steps=s2.total_steps,
        training=train_summary,
        train_seconds=round(t_train, 1),
    )
    curves = {j.name: read_json(j.curve_path) for j in jobs}
    n_followers = len(cfg.formation.slots_m)
    write_curves_csv(curves, paths.reports / "plots" / "stage2_curves.csv")
    groups = {
        "GPTD3 (TD3_2 on frozen TD3_1)": {n: c for n, c in curves.items() if n.startswith("td3_2_")},
        "DDPG from scratch": {n: c for n, c in curves.items() if n.startswith("ddpg_")},
        "TD3 from scratch": {n: c for n, c in curves.items() if n.startswith("td3_s")},
    }
    figures = {
        "stage2_fig5": plot_learning_curves(
            groups,
            f"Formation task: episode total reward of the {n_followers} followers ({cfg.profile} profile)",
            smooth=5,
            colors=dict(zip(groups, (CONTROLLER_COLORS[m] for m in ("gptd3", "ddpg", "td3")), strict=True)),
            step_scale=1.0 / n_followers,
            xlabel="learning steps (formation control steps; each gives one transition per follower)",
        ),
        "stage2_fig8": plot_fig8(metrics, backend="gp"),
        "stage2_fig8_plant": plot_fig8(metrics, backend="plant"),
        "stage2_fig9": plot_fig9(rows, cfg, steps=(240, 960, 1920, 2600)),
    }
    for name, fig in figures.items():
        save_figure(fig, paths.figure(name))
    record(rows, cfg, paths.recordings / "stage2.rrd")
    metrics["wall_seconds"] = round(time.perf_counter() - t0, 1)
    write_json(paths.metric("stage2"), metrics)
    table = pd.DataFrame(
        [
            {
                "method": m,
                "backend": b,
                "runs": d["n_runs"],
                "total_reward_median": d["total_reward_median"],
                "mean_e_d": d["mean_e_d"],
                "mean_e_c": d["mean_e_c"],
                "mean_e_c_k960": d["mean_e_c_k960"],
            }
            for m, per in metrics.items()
            if m in METHODS
            for b, d in per.items()
        ]
    )
    return StageResult(
        metrics,
        {"summary": table, "improvement": pd.DataFrame(metrics["improvement"]).T},
        figures,
        metrics["wall_seconds"],
    )
