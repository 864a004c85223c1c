"""Stage-2 evaluation: formation rollouts, per-episode metrics, summaries and paired improvements.

Every method's runs face the same start poses and, on the plants, the same noise realisations (seeds
2000, 2001, ...). TD3_2 seed s runs on TD3_1 seed s, so the improvement of GPTD3 over TD3_1 alone is
paired by seed.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gptd3.agents import parts
from gptd3.agents.formations import METHODS, FormationPolicy, FormationRun, make_policy
from gptd3.core.config import Config, PlantChange
from gptd3.core.paths import Paths
from gptd3.envs.dynamics import NOISY, evaluated_backends
from gptd3.envs.formation import FormationEnv
from gptd3.evaluation.metrics import bootstrap_ci
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.saved import load_model

K_EARLY = 960  # the paper's "before k = 960"
NOISE_SEED = 2000
SUMMARY_KEYS = (
    "total_reward",
    "total_reward_k960",
    "mean_e_d",
    "mean_e_c",
    "mean_e_d_k960",
    "mean_e_c_k960",
    "final_e_d",
    "contacts",
    "contact_s",
    "min_distance_m",
)


def rollout(env: FormationEnv, policy: FormationPolicy, seed: int) -> dict[str, np.ndarray]:
    """One formation episode of a recording environment; returns its trace arrays."""
    policy.reset()
    obs, infos = env.reset(seed=seed)
    trace = env.trace
    while env.agents:
        obs, _, _, _, infos = env.step(policy.act(obs, infos))
    return trace.arrays(env)


def contact_metrics(arr: dict[str, np.ndarray], body_radius_m: float, dt_s: float) -> dict:
    """Robot-robot contacts of one episode, from the centres of the followers and the leader.

    Two round bodies touch when their centres are closer than twice the body radius (in the physics they
    then push each other apart; in the GP and kinematic models they pass through). ``contacts`` counts
    contact onsets summed over robot pairs, ``contact_s`` the time during which some pair touches, and
    ``min_distance_m`` is the smallest centre distance of any pair over the episode.
    """
    centres = np.concatenate([arr["pose"][..., :2], arr["leader"][:, None, :]], axis=1)  # (K+1, N+1, 2)
    i, j = np.triu_indices(centres.shape[1], k=1)
    dist = np.linalg.norm(centres[:, i] - centres[:, j], axis=-1)  # (K+1, pairs)
    touch = dist < 2 * body_radius_m
    onsets = touch[0].sum() + (touch[1:] & ~touch[:-1]).sum()
    return {
        "contacts": int(onsets),
        "contact_s": float(touch.any(axis=1).sum() * dt_s),
        "min_distance_m": float(dist.min()),
    }


def episode_metrics(arr: dict[str, np.ndarray], cfg: Config) -> dict:
    """Per-follower and whole-formation metrics of one episode (whole episode and k <= 960), and the
    formation's contacts (:func:`contact_metrics`)."""
    n_early_ctrl = K_EARLY // cfg.scenario.control_every
    rew, e_d, e_c = arr["reward"], arr["e_d"], arr["e_c"]  # (C, N), (K+1, N), (K+1, N)

    def metrics(sl: slice | int) -> dict:
        return {
            "total_reward": float(rew[:, sl].sum()),
            "total_reward_k960": float(rew[:n_early_ctrl, sl].sum()),
            "mean_e_d": float(e_d[:, sl].mean()),
            "mean_e_c": float(e_c[:, sl].mean()),
            "mean_e_d_k960": float(e_d[: K_EARLY + 1, sl].mean()),
            "mean_e_c_k960": float(e_c[: K_EARLY + 1, sl].mean()),
            "final_e_d": float(e_d[-1, sl].mean()),
        }

    out = metrics(slice(None)) | contact_metrics(arr, cfg.robot.body_radius_m, cfg.scenario.dt_s)
    out["per_follower"] = {a: metrics(i) for i, a in enumerate(cfg.formation.slots_m)}
    return out


def evaluate(
    cfg: Config,
    paths: Paths,
    runs: Sequence[FormationRun],
    backends: Sequence[str] | None = None,
    change: PlantChange | None = None,
    keep_traces: bool = True,
) -> list[dict]:
    """Evaluate formation runs on each backend (default :func:`~gptd3.envs.dynamics.evaluated_backends`),
    with an optional change of the true plant. Returns one row per (run, backend, episode) with the metrics
    and, if ``keep_traces``, the trace arrays."""
    models: dict[str, object] = {}  # each TD3_1 serves a td3_1 run and a gptd3 run: load it once

    def load(path: str, algo: str):
        if path not in models:
            models[path] = load_model(path, algo)
        return models[path]

    names = list(cfg.formation.slots_m)
    rows = []
    for backend in evaluated_backends(cfg.plant) if backends is None else backends:
        n_eps = cfg.stage2.eval_plant_episodes if backend in NOISY else 1
        predictor = FastGPPredictor(gp_mod.load_models(paths.gp_models), names) if backend == "gp" else None
        dyn = parts.formation_dynamics(cfg, backend, predictor, change)
        for run in runs:
            env = parts.formation_env(cfg, dyn, train=False, record=True)
            policy = make_policy(cfg, env, run, load)
            for ep in range(n_eps):
                arr = rollout(env, policy, NOISE_SEED + ep)
                rows.append(
                    {
                        "method": run.method,
                        "run": run.name,
                        "seed": run.seed,
                        "backend": backend,
                        "episode": ep,
                        **episode_metrics(arr, cfg),
                        "trace": arr if keep_traces else None,
                    }
                )
    return rows


def runs_of(rows: list[dict]) -> dict:
    """Rows grouped by (method, backend, run)."""
    per_run: dict = {}
    for r in rows:
        per_run.setdefault((r["method"], r["backend"], r["run"]), []).append(r)
    return per_run


def _mean(rows: list[dict], key: str) -> float:
    return float(np.mean([r[key] for r in rows]))


def summarise(rows: list[dict]) -> dict:
    """``stage2.json``: per method and backend (medians over runs of the per-run episode means), and the
    paired per-seed improvement of every method over the method it ``improves_on``."""
    out: dict = {}
    per_run = runs_of(rows)
    for (method, backend, run), rs in per_run.items():
        d = out.setdefault(method, {}).setdefault(
            backend, {"runs": [], "seeds": [], **{k: [] for k in SUMMARY_KEYS}, "per_follower_runs": []}
        )
        d["runs"].append(run)
        d["seeds"].append(rs[0]["seed"])
        d["closest_m"] = min(d.get("closest_m", np.inf), min(r["min_distance_m"] for r in rs))
        for k in SUMMARY_KEYS:
            d[k].append(_mean(rs, k))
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
            for k in SUMMARY_KEYS[1:]:
                d[k] = float(np.median(d[k]))
            d["n_runs"] = len(d["runs"])
    improvements = {}
    for method in out:
        base = METHODS[method].improves_on if method in METHODS else None
        if base and base in out:
            backends = dict.fromkeys(b for _m, b, _r in per_run)
            improvements[method] = {b: imp for b in backends if (imp := improvement_over(per_run, method, b, base))}
    out["improvement"] = improvements.get("gptd3", {})
    out["improvements"] = improvements
    return out


def _pct_drop(new: float, old: float) -> float:
    return 100 * (old - new) / old


def improvement_over(per_run: dict, method: str, backend: str, base: str = "td3_1") -> dict | None:
    """Paired per-seed improvement of ``method`` over ``base`` on ``backend`` with bootstrap 95 % CIs.

    ``per_run`` maps (method, backend, run) to that run's episode rows; seeds pair the runs (TD3_2 seed s
    runs on TD3_1 seed s, and both face the same noise realisations).
    """
    keys = ("total_reward", "total_reward_k960", "mean_e_c", "mean_e_c_k960")
    by_seed: dict = {}
    for (m, b, _run), rs in per_run.items():
        if b == backend and m in (method, base):
            by_seed.setdefault(rs[0]["seed"], {})[m] = {k: _mean(rs, k) for k in keys}
    seeds = sorted(s for s, v in by_seed.items() if len(v) == 2)
    if not seeds:
        return None
    pairs = [(by_seed[s][method], by_seed[s][base]) for s in seeds]
    series = {
        "total_reward_delta": [n["total_reward"] - o["total_reward"] for n, o in pairs],
        "e_c_reduction_pct": [_pct_drop(n["mean_e_c"], o["mean_e_c"]) for n, o in pairs],
        "e_c_k960_reduction_pct": [_pct_drop(n["mean_e_c_k960"], o["mean_e_c_k960"]) for n, o in pairs],
        "reward_k960_gain_pct": [
            100 * (n["total_reward_k960"] - o["total_reward_k960"]) / abs(o["total_reward_k960"]) for n, o in pairs
        ],
    }
    out: dict = {"seeds": seeds}
    for name, vals in series.items():
        out[name] = vals
        out[f"{name}_median"] = float(np.median(vals))
        out[f"{name}_ci95"] = bootstrap_ci(vals)
    return out
