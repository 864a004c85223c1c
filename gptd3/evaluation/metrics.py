"""Per-episode metrics and the statistics every stage reports (settling, errors, bootstrap intervals)."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np


def settling_step(e_d: np.ndarray, tol: float, dwell_steps: int = 0) -> int | None:
    """The physics step k from which the error stays below ``tol`` to the end of the episode, provided
    that stretch lasts at least ``dwell_steps`` steps; None otherwise.

    A run whose error first stays below the tolerance at step 2987 of 3000 has not settled under a
    5 s dwell (500 steps at dt = 0.01 s): it must be inside from some k <= K - dwell_steps on.

    Args:
        e_d: ``(K+1,)`` position error at every physics step (m).
        tol: Settling tolerance (m); "below" is strict.
        dwell_steps: Minimum length of the final stretch inside the tolerance, in physics steps
            (0 = the old reading: inside at the last step is enough).
    """
    e_d = np.asarray(e_d)
    last = len(e_d) - 1
    above = np.nonzero(e_d >= tol)[0]
    k = 0 if len(above) == 0 else int(above[-1]) + 1
    if k > last or last - k < dwell_steps:
        return None
    return k


def iae(e_d: np.ndarray, dt: float) -> float:
    """Integrated absolute position error over the episode, sum_k e_d(k) dt (m s)."""
    return float(np.sum(np.asarray(e_d)[1:]) * dt)


def rmse_after(e_d: np.ndarray, k: int | None) -> float | None:
    """RMS position error from step k to the end (m); None if the run never settles."""
    if k is None:
        return None
    return float(np.sqrt(np.mean(np.asarray(e_d)[k:] ** 2)))


def median_or_none(values: Sequence[float | None]) -> float | None:
    """Median of the non-None values, None if there are none."""
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def settled_fraction(steps: Sequence[int | None]) -> float:
    """Fraction of runs that settled (a settling step that is not None)."""
    return float(np.mean([s is not None for s in steps])) if len(steps) else float("nan")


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
    # One (n, len) draw is the same stream as n draws of len; median and mean then run as one array call.
    resamples = x[rng.integers(0, len(x), (n, len(x)))]
    vectorised = stat in (np.median, np.mean)
    boots = stat(resamples, axis=1) if vectorised else np.array([stat(r) for r in resamples])
    lo, hi = np.quantile(boots, [(1 - level) / 2, 1 - (1 - level) / 2])
    return [float(lo), float(hi)]


def settling_ci(steps: Sequence[int | None], horizon: int) -> list[float | None]:
    """Bootstrap CI of the median settling step, a run that never settles counting as later than any
    (an end of the interval past the horizon reads as None, i.e. "never")."""
    v = [horizon + 1 if x is None else x for x in steps]
    return [None if b > horizon else b for b in bootstrap_ci(v)]


def settled_ci_two_way(settled: np.ndarray, n: int = 2000, seed: int = 0, level: float = 0.95) -> list[float]:
    """Percentile bootstrap interval of the settled share of a ``(policies, scenarios)`` table of 0 / 1,
    redrawing the policies (training seeds) and the scenarios, each with replacement (seeded)."""
    x = np.asarray(settled, dtype=float)
    if x.size == 0:
        return [float("nan"), float("nan")]
    rng = np.random.default_rng(seed)
    rows = rng.integers(0, x.shape[0], (n, x.shape[0]))
    cols = rng.integers(0, x.shape[1], (n, x.shape[1]))
    boots = np.array([x[r][:, c].mean() for r, c in zip(rows, cols, strict=True)])
    lo, hi = np.quantile(boots, [(1 - level) / 2, 1 - (1 - level) / 2])
    return [float(lo), float(hi)]
