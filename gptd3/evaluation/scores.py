"""Scores over scenarios x seeds with rliable: a per-scenario score that sees speed, its IQM with a stratified
bootstrap interval, and the probability that one controller improves on another.

A controller's runs on a set of scenarios form a ``(runs, scenarios)`` table (a run is one trained seed; a
classical controller is one run). Two scores per cell (docs/method.md "Scores over scenarios and seeds"):

* **settled**: 1 where the run settles (dwell definition), else 0; its mean is the settled share;
* **speed**: ``min(1, bound / step)``, the scenario's physical lower bound on the settling step over the step
  the run settled at, 0 where it never settles (1 for a run that settles at the bound; a bound of 0, a start
  already inside the tolerance, scores 1 when the run settles at step 0 and 0 after it).

:func:`iqm_ci` is rliable's interquartile mean with rliable's stratified bootstrap (runs redrawn within each
scenario, and the scenarios redrawn); :func:`probability_of_improvement` is rliable's average probability of
improvement, a point value (its bootstrap runs one Mann-Whitney test per scenario and resample: minutes for a
report's comparisons). rliable 1.2.0 declares ``arch < 8``, but no arch before 8 imports under pandas 3, and
arch 8 renamed the bootstrap's ``random_state`` to ``seed``: :class:`_Stratified` is rliable's stratified
bootstrap built with arch 8's keyword. It draws its indices from NumPy's global generator
(``np.random.choice``), so every interval runs inside :func:`_seeded`, which seeds it and then restores it: the
same table gives the same interval every time.

rliable's stratified bootstrap redraws the runs of each scenario independently, so it does not see that one
seed fails on every scenario; the settled share's interval, which the choice of training dynamics reports,
stays :func:`gptd3.evaluation.metrics.settled_ci_two_way`, which redraws whole seeds (docs/method.md).
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Sequence

import arch.bootstrap as arch_bs
import numpy as np
from rliable import library, metrics

from gptd3.evaluation.metrics import median_or_none

REPS = 2000
"""Bootstrap resamples of every interval of this module."""


def speed_score(step: int | None, bound: int) -> float:
    """A run's speed score on one scenario (module docstring): ``min(1, bound / step)``, 0 where it never
    settles."""
    if step is None:
        return 0.0
    if step <= bound:
        return 1.0
    return bound / step


def tables(steps: Sequence[Sequence[int | None]], bounds: Sequence[int]) -> dict[str, np.ndarray]:
    """``{"settled", "speed"}``: the ``(runs, scenarios)`` tables of both scores, from each run's settling steps
    on the scenarios (None = never) and each scenario's bound."""
    if any(len(s) != len(bounds) for s in steps):
        raise ValueError(f"scores: every run needs one settling step per scenario ({len(bounds)})")
    settled = np.array([[s is not None for s in run] for run in steps], dtype=float).reshape(len(steps), len(bounds))
    speed = np.array([[speed_score(s, b) for s, b in zip(run, bounds, strict=True)] for run in steps], dtype=float)
    return {"settled": settled, "speed": speed.reshape(settled.shape)}


@contextlib.contextmanager
def _seeded(seed: int) -> Iterator[None]:
    state = np.random.get_state()  # noqa: NPY002 (rliable draws from the legacy global generator)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


class _Stratified(library.StratifiedBootstrap):
    """rliable's stratified bootstrap (runs redrawn within each scenario; ``task_bootstrap``: the scenarios too),
    built with arch 8's ``seed`` (module docstring)."""

    def __init__(self, scores: np.ndarray, seed: int, task_bootstrap: bool) -> None:
        arch_bs.IIDBootstrap.__init__(self, scores, seed=seed)
        self._args_shape = scores.shape
        self._num_tasks = scores.shape[1]
        self._parameters = [self._num_tasks, task_bootstrap]
        self._task_bootstrap = task_bootstrap
        self._strata_indices = self._get_strata_indices()


def _check(table: np.ndarray) -> np.ndarray:
    t = np.asarray(table, dtype=float)
    if t.ndim != 2 or t.size == 0:
        raise ValueError(f"scores: expected a non-empty (runs, scenarios) table, got shape {t.shape}")
    return t


def iqm(table: np.ndarray) -> float:
    """rliable's interquartile mean of a ``(runs, scenarios)`` table (the mean of its middle 50 % of cells)."""
    return float(metrics.aggregate_iqm(_check(table)))


def _interval(bs: arch_bs.IIDBootstrap, func, seed: int, reps: int) -> list[float]:
    with _seeded(seed):
        lo, hi = bs.conf_int(func, reps=reps, method="percentile", size=0.95)
    return [float(lo[0]), float(hi[0])]


def iqm_ci(table: np.ndarray, seed: int = 0, reps: int = REPS, task_bootstrap: bool = True) -> list[float]:
    """rliable's 95 % percentile interval of :func:`iqm` under its stratified bootstrap (seeded)."""
    t = _check(table)
    bs = _Stratified(t, seed, task_bootstrap)
    return _interval(bs, lambda s: np.array([metrics.aggregate_iqm(s)]), seed, reps)


def mean_ci(table: np.ndarray, seed: int = 0, reps: int = REPS, task_bootstrap: bool = True) -> list[float]:
    """rliable's 95 % percentile interval of the table's mean under the same stratified bootstrap (seeded)."""
    t = _check(table)
    bs = _Stratified(t, seed, task_bootstrap)
    return _interval(bs, lambda s: np.array([metrics.aggregate_mean(s)]), seed, reps)


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> float:
    """rliable's average probability of improvement of ``x`` over ``y`` (both ``(runs, scenarios)``, the same
    scenarios): per scenario P(X > Y) + P(X = Y) / 2 over their runs, averaged over the scenarios."""
    x, y = _check(x), _check(y)
    if x.shape[1] != y.shape[1]:
        raise ValueError(f"scores: improvement needs the same scenarios, got {x.shape[1]} and {y.shape[1]}")
    return float(metrics.probability_of_improvement(x, y))


def summarise(steps: dict[str, Sequence[int | None]], bounds: Sequence[int], horizon: int) -> dict:
    """A score's point values from its runs' settling steps on the feasible scenarios (``steps``: run -> one step
    per scenario, None = never) and the scenarios' bounds: what a redraw of its seeds recomputes
    (:mod:`gptd3.evaluation.resample`).

    Returns:
        ``{settled_fraction, speed_iqm, settling_step_median, settling_step_median_unsettled_as_never, n_runs,
        n_feasible, per_run: {run: settled share}, steps, bounds, horizon}``.
    """
    never = horizon + 1
    flat = [s for run in steps.values() for s in run]
    table = tables(list(steps.values()), bounds)
    return {
        "settled_fraction": float(table["settled"].mean()) if table["settled"].size else float("nan"),
        "speed_iqm": iqm(table["speed"]) if table["speed"].size else float("nan"),
        "settling_step_median": median_or_none(flat),
        "settling_step_median_unsettled_as_never": float(np.median([never if s is None else s for s in flat]))
        if flat
        else float("nan"),
        "n_runs": len(steps),
        "n_feasible": len(bounds),
        "per_run": {
            n: float(np.mean([s is not None for s in run])) if run else float("nan") for n, run in steps.items()
        },
        "steps": {n: list(run) for n, run in steps.items()},
        "bounds": list(bounds),
        "horizon": horizon,
    }
