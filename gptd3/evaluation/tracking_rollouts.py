"""Stage-1 evaluation: rollouts of tracking controllers, per-episode metrics and their summaries.

Deterministic backends (``gp``, ``nominal``) run one episode per (controller, start); the noisy plants
(``plant`` and its ``kinematic`` counterpart) run ``stage1.eval_plant_episodes`` noise realisations with
seeds 1000, 1001, ..., the same for every controller, so controllers are compared on the same noise.

Episodes run batched, one controller call per control step for the whole batch of a controller:

* on the deterministic backends (``gp``, ``nominal``) every start in one
  :class:`~gptd3.envs.batch.BatchTrackingEnv` (one dynamics call per step, :func:`rollout_vectorised`);
* on the noisy or stateful plants every (start, noise realisation) in its own ``TrackingEnv``, with its
  own generator and (for the physics) its own scene, stepped in lockstep (:func:`rollout_batch`).

Every controller computes a batch row exactly as alone and both environments compute each episode as
``TrackingEnv`` does alone, so the metrics equal one-at-a-time :func:`rollout` episodes
(tests/test_batch.py).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gptd3.agents import parts
from gptd3.control.laws import Controller, batched, stack_infos
from gptd3.core.config import Config, PlantChange, ScenarioConfig
from gptd3.envs.batch import DETERMINISTIC, BatchTrackingEnv
from gptd3.envs.dynamics import NOISY, evaluated_backends
from gptd3.envs.tracking import TrackingEnv
from gptd3.evaluation.metrics import iae, median_or_none, rmse_after, settled_fraction, settling_step
from gptd3.models.predictor import FastGPPredictor
from gptd3.robot.scenario import STARTS

NOISE_SEED = 1000


@dataclass
class Episode:
    """One evaluated episode: the trace arrays (see :class:`~gptd3.envs.tracking.Trace`) and its return."""

    arrays: dict[str, np.ndarray]
    total_reward: float


def rollout(env: TrackingEnv, controller: Controller, seed: int, options: dict | None = None) -> Episode:
    """Run one episode of a recording ``TrackingEnv`` under ``controller``."""
    controller.reset()
    obs, info = env.reset(seed=seed, options=options)
    total, done = 0.0, False
    while not done:
        obs, r, terminated, truncated, info = env.step(controller.act(obs, info))
        total += float(r)
        done = terminated or truncated
    return Episode(env.trace.arrays(), total)


def rollout_batch(envs: Sequence[TrackingEnv], controller: Controller, seeds: Sequence[int]) -> list[Episode]:
    """Run one episode on each of ``envs`` (recording) under ``controller``, all in lockstep: the
    controller decides for the whole batch at once (``act_batch``), each environment steps its own
    episode. The same episodes as ``[rollout(env, controller, seed) ...]``."""
    controller = batched(controller)
    controller.reset(len(envs))
    first = [env.reset(seed=int(s)) for env, s in zip(envs, seeds, strict=True)]
    obs = np.stack([o for o, _ in first])
    infos = [i for _, i in first]
    totals = [0.0] * len(envs)
    done = False
    while not done:
        actions = controller.act_batch(obs, stack_infos(infos))
        steps = [env.step(a) for env, a in zip(envs, actions, strict=True)]
        obs = np.stack([st[0] for st in steps])
        infos = [st[4] for st in steps]
        totals = [t + float(st[1]) for t, st in zip(totals, steps, strict=True)]
        ended = [st[2] or st[3] for st in steps]
        if any(ended) and not all(ended):
            raise RuntimeError("rollout_batch: the episodes of a batch must end at the same step")
        done = all(ended)
    return [Episode(env.trace.arrays(), t) for env, t in zip(envs, totals, strict=True)]


def rollout_vectorised(env: BatchTrackingEnv, controller: Controller) -> list[Episode]:
    """Run the B episodes of ``env`` under ``controller`` (one ``act_batch`` per control step)."""
    controller = batched(controller)
    controller.reset(env.n)
    obs, info = env.reset()
    totals = np.zeros(env.n)
    done = False
    while not done:
        obs, reward, done, info = env.step(controller.act_batch(obs, info))
        totals = totals + reward
    return [Episode(t.arrays(), float(total)) for t, total in zip(env.traces(), totals, strict=True)]


def episode_metrics(ep: Episode, sc: ScenarioConfig) -> dict[str, float | int | None]:
    """Stage-1 metrics of one episode: settling (dwell definition), IAE, RMSE after settling, return and
    final error."""
    e = ep.arrays["e_d"]
    k = settling_step(e, sc.settle_tol_m, sc.settle_dwell_steps)
    return {
        "settling_step": k,
        "iae": iae(e, sc.dt_s),
        "rmse": rmse_after(e, k),
        "reward": ep.total_reward,
        "final_error": float(e[-1]),
    }


def evaluate(
    cfg: Config,
    controllers: dict[str, dict[str, Controller]],
    predictor: FastGPPredictor | None,
    starts: Sequence[str | tuple] = STARTS,
    backends: Sequence[str] | None = None,
    path: str | None = None,
    change: PlantChange | None = None,
    keep_traces: bool = True,
    noise_runs: int | None = None,
) -> list[dict]:
    """Every controller from every start on every backend, on ``stage1.eval_robot``.

    Args:
        controllers: ``{family: {run name: controller}}`` (see :func:`gptd3.agents.trackers.build_controllers`).
        predictor: The fitted GPs (needed by the ``gp`` backend).
        starts: Names of ``scenario.starts`` or explicit ``(x, y, theta)`` poses.
        backends: Default :func:`~gptd3.envs.dynamics.evaluated_backends`.
        path: Leader path (default ``scenario.path``).
        change: A change of the true plant (robustness conditions).
        keep_traces: Keep each episode's trace arrays in its row.
        noise_runs: Noise realisations per start on the noisy backends (default ``stage1.eval_plant_episodes``).

    Returns:
        One row per episode: family, controller, start, backend, episode, metrics, trace.
    """
    rows = []
    for backend in evaluated_backends(cfg.plant) if backends is None else backends:
        n_eps = (noise_runs or cfg.stage1.eval_plant_episodes) if backend in NOISY else 1
        episodes = _backend_episodes(cfg, controllers, predictor, backend, starts, n_eps, path, change)
        for si, start in enumerate(starts):
            for (family, name), eps in episodes.items():
                for ep in range(n_eps):
                    episode = eps[si * n_eps + ep]
                    rows.append(
                        {
                            "family": family,
                            "controller": name,
                            "start": start,
                            "backend": backend,
                            "episode": ep,
                            **episode_metrics(episode, cfg.scenario),
                            "trace": episode.arrays if keep_traces else None,
                        }
                    )
    return rows


def _backend_episodes(
    cfg: Config,
    controllers: dict[str, dict[str, Controller]],
    predictor: FastGPPredictor | None,
    backend: str,
    starts: Sequence[str | tuple],
    n_eps: int,
    path: str | None,
    change: PlantChange | None,
) -> dict[tuple[str, str], list[Episode]]:
    """The episodes of every controller on one backend, ``{(family, run name): episodes}``, the episodes
    start by start with ``n_eps`` noise realisations each (see :func:`evaluate`)."""
    robot = cfg.stage1.eval_robot
    shared = parts.dynamics(backend, cfg, [robot], predictor, change)
    poses = [cfg.scenario.starts[s] if isinstance(s, str) else s for s in starts]
    runs = [(f, n, c) for f, by_name in controllers.items() for n, c in by_name.items()]
    if backend in DETERMINISTIC:  # no noise, no state: one batched environment (they ignore ``change``)
        env = parts.batch_env(cfg, shared, robot, poses, path=path)
        return {(f, n): rollout_vectorised(env, c) for f, n, c in runs}
    envs = []  # one environment per (start, noise realisation), a stateful scene each
    for pose in poses:
        for _ in range(n_eps):
            dyn = parts.dynamics(backend, cfg, [robot], predictor, change) if shared.stateful and envs else shared
            envs.append(parts.tracking_env(cfg, dyn, [robot], path=path, start=pose, record=True))
    seeds = [NOISE_SEED + ep for _ in starts for ep in range(n_eps)]
    return {(f, n): rollout_batch(envs, c, seeds) for f, n, c in runs}


def _steps(values) -> list[int | None]:
    return [None if v is None else int(v) for v in values]


def summary_of(rows: list[dict]) -> dict:
    """Statistics over a group of episode rows (one family, start and backend)."""
    steps = _steps(r["settling_step"] for r in rows)
    return {
        "settling_step_median": median_or_none(steps),
        "settled_fraction": settled_fraction(steps),
        "settling_steps": steps,
        "iae_median": float(np.median([r["iae"] for r in rows])),
        "rmse_median": median_or_none([r["rmse"] for r in rows]),
        "reward_median": float(np.median([r["reward"] for r in rows])),
        "final_error_median": float(np.median([r["final_error"] for r in rows])),
        "runs": [str(r["controller"]) for r in rows],
    }


def summarise(rows: list[dict]) -> dict:
    """``{family: {start: {backend: summary}}}`` in the shape of ``stage1.json`` (see :func:`summary_of`)."""
    groups: dict = {}
    for r in rows:
        groups.setdefault(r["family"], {}).setdefault(r["start"], {}).setdefault(r["backend"], []).append(r)
    return {
        fam: {start: {b: summary_of(rs) for b, rs in per_b.items()} for start, per_b in per.items()}
        for fam, per in groups.items()
    }
