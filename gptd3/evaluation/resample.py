"""Bootstrap replicates of a run's metrics over its seeds: would a verdict survive another draw of seeds?

A learned controller's numbers move with its training seed (and, between machines, with the last bits of
the floating point, which TD3 amplifies into different policies). A verdict read from N seeds is only as
firm as its stability under a redraw of those N seeds. :func:`resample_metrics` builds one bootstrap
replicate of a metrics tree (the JSON the stages write): every group of episodes is redrawn seed by seed,
with replacement, and the summaries a verdict reads are recomputed from the redrawn runs:

* a settling summary (a mapping with ``settling_steps`` and the ``runs`` that produced them, one name per
  episode, e.g. ``td3_1_s3``): its runs are grouped by name (one group per trained policy; a classical
  controller is one group, so it does not vary), the groups are redrawn, and ``settled_fraction`` and
  ``settling_step_median`` are recomputed;
* a per-seed mapping (``seeds`` plus lists with one number per seed, e.g. stage 2's paired
  ``total_reward_delta``): the seeds are redrawn and every ``<list>_median`` and ``<list>_ci95`` beside
  a redrawn list is recomputed.

Everything else (means over seeds stored without their per-seed values, validation scores) stays as it
was, so the flip probabilities built on these replicates are lower bounds.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar

import numpy as np

from gptd3.evaluation.metrics import median_or_none, settled_fraction

T = TypeVar("T")

CI_RESAMPLES = 100
"""Resamples of the interval recomputed inside a replicate (the stages' own intervals use 10 000)."""


def _ci95(values: list[float], rng: np.random.Generator) -> list[float]:
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return [float(x[0]), float(x[0])] if len(x) else [float("nan"), float("nan")]
    boots = np.median(x[rng.integers(0, len(x), (CI_RESAMPLES, len(x)))], axis=1)
    lo, hi = np.quantile(boots, [0.025, 0.975])
    return [float(lo), float(hi)]


def _redrawn_settling(node: dict, rng: np.random.Generator) -> dict:
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(node["runs"]):
        groups.setdefault(str(name), []).append(i)
    if len(groups) < 2:
        return node
    members = list(groups.values())
    idx = [i for g in rng.integers(0, len(members), len(members)) for i in members[g]]
    steps = [node["settling_steps"][i] for i in idx]
    return {
        **node,
        "settling_steps": steps,
        "runs": [node["runs"][i] for i in idx],
        "settling_step_median": median_or_none(steps),
        "settled_fraction": settled_fraction(steps),
    }


def _per_seed_lists(node: dict) -> list[str]:
    n = len(node["seeds"])
    return [
        k
        for k, v in node.items()
        if k != "seeds" and isinstance(v, list) and len(v) == n and all(isinstance(x, (int, float)) for x in v)
    ]


def _redrawn_seeds(node: dict, rng: np.random.Generator) -> dict:
    keys = _per_seed_lists(node)
    n = len(node["seeds"])
    if n < 2 or not keys:
        return node
    idx = rng.integers(0, n, n)
    out = {**node, "seeds": [node["seeds"][i] for i in idx]}
    for k in keys:
        vals = [float(node[k][i]) for i in idx]
        out[k] = vals
        if f"{k}_median" in node:
            out[f"{k}_median"] = float(np.median(vals))
        if f"{k}_ci95" in node:
            out[f"{k}_ci95"] = _ci95(vals, rng)
    return out


def _resampled(node: dict, rng: np.random.Generator) -> dict | None:
    """The redrawn copy of one node, or None where the node is not one :func:`resample_metrics` redraws."""
    if isinstance(node.get("settling_steps"), list) and isinstance(node.get("runs"), list):
        return _redrawn_settling(node, rng)
    if isinstance(node.get("seeds"), list) and len(node["seeds"]) > 1 and _per_seed_lists(node):
        return _redrawn_seeds(node, rng)
    return None


def _plan(tree: Any, path: tuple = ()) -> list[tuple]:
    """Paths (keys from the root, parents before children) of every node a replicate redraws."""
    out = []
    if isinstance(tree, dict):
        if _resampled(tree, np.random.default_rng(0)) is not None:
            out.append(path)
        for k, v in tree.items():
            out += _plan(v, (*path, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += _plan(v, (*path, i))
    return out


def replicate_fn(tree: Any) -> Callable[[np.random.Generator], Any]:
    """A function drawing bootstrap replicates of ``tree``: it finds the nodes to redraw once and then
    copies only the containers on the way to them, sharing everything else with ``tree`` (read-only)."""
    plan = _plan(tree)

    def draw(rng: np.random.Generator) -> Any:
        root = _copy(tree)
        for path in plan:
            parent = root
            for key in path[:-1]:
                parent[key] = _copy(parent[key])
                parent = parent[key]
            if not path:
                root = _resampled(root, rng)
            else:
                parent[path[-1]] = _resampled(parent[path[-1]], rng)
        return root

    return draw


def _copy(node: Any) -> Any:
    return dict(node) if isinstance(node, dict) else list(node) if isinstance(node, list) else node


def resample_metrics(tree: Any, rng: np.random.Generator) -> Any:
    """One bootstrap replicate of a metrics tree (see the module docstring); ``tree`` is not changed."""
    return replicate_fn(tree)(rng)


def flip_probability(reading: Callable[[T], Any], replicates: list[T], original: Any) -> float | None:
    """Share of ``replicates`` on which ``reading`` differs from ``original`` (None: nothing to flip)."""
    if original is None or not replicates:
        return None
    return float(np.mean([reading(r) != original for r in replicates]))
