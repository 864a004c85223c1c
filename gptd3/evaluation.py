"""Episode rollouts and the metrics every stage reports (settling, errors, rewards, bootstrap intervals)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from gptd3.control import Controller


def settling_step(e_d: np.ndarray, tol: float) -> int | None:
    """First physics step k after which the error stays below ``tol`` to the end; None if never.

    Args:
        e_d: ``(K+1,)`` position error at every physics step (m).
        tol: Settling tolerance (m).
    """
    e_d = np.asarray(e_d)
    above = np.nonzero(e_d >= tol)[0]
    if len(above) == 0:
        return 0
    last = int(above[-1])
    return None if last == len(e_d) - 1 else last + 1


def iae(e_d: np.ndarray, dt: float) -> float:
    """Integrated absolute position error over the episode, sum_k e_d(k) dt (m s)."""
    return float(np.sum(np.asarray(e_d)[1:]) * dt)


def rmse_after(e_d: np.ndarray, k: int | None) -> float | None:
    """RMS position error from step k to the end (m); None if the run never settles."""
    if k is None:
        return None
    return float(np.sqrt(np.mean(np.asarray(e_d)[k:] ** 2)))


@dataclass
class Episode:
    """One evaluated episode: the trace arrays (see :class:`~gptd3.envs.tracking.Trace`) and its return."""

    arrays: dict[str, np.ndarray]
    total_reward: float


def rollout(env, controller: Controller, seed: int, options: dict | None = None) -> Episode:
    """Run one episode of a recording ``TrackingEnv`` under ``controller``."""
    controller.reset()
    obs, info = env.reset(seed=seed, options=options)
    total, done = 0.0, False
    while not done:
        obs, r, terminated, truncated, info = env.step(controller.act(obs, info))
        total += float(r)
        done = terminated or truncated
    return Episode(env.trace.arrays(), total)


def tracking_metrics(ep: Episode, tol: float, dt: float) -> dict[str, float | int | None]:
    """Stage-1 metrics of one episode."""
    e = ep.arrays["e_d"]
    k = settling_step(e, tol)
    return {
        "settling_step": k,
        "iae": iae(e, dt),
        "rmse": rmse_after(e, k),
        "reward": ep.total_reward,
        "final_error": float(e[-1]),
    }


def median_or_none(values: Sequence[float | None]) -> float | None:
    """Median of the non-None values, None if there are none."""
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def bootstrap_ci(
    values: Sequence[float],
    stat: Callable[[np.ndarray], float] = np.median,
    n: int = 10_000,
    seed: int = 0,
    level: float = 0.95,
) -> list[float]:
    """Percentile bootstrap interval of ``stat`` over ``values`` (seeded, so reruns give the same)."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return [float("nan"), float("nan")]
    if len(x) == 1:
        return [float(x[0]), float(x[0])]
    rng = np.random.default_rng(seed)
    boots = np.array([stat(x[rng.integers(0, len(x), len(x))]) for _ in range(n)])
    lo, hi = np.quantile(boots, [(1 - level) / 2, 1 - (1 - level) / 2])
    return [float(lo), float(hi)]
