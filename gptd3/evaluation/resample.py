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
  a redrawn list is recomputed;
* a validation score (``steps``: one list of settling steps per run, with the scenarios' ``bounds``): its runs are
  redrawn and its point values recomputed (:func:`gptd3.evaluation.scores.summarise`; its intervals stay).

Everything else (means over seeds stored without their per-seed values) stays as it was, so the flip
probabilities built on these replicates are lower bounds.

What a replicate keeps of each node is a :data:`Pick`: :func:`bootstrap` redraws with replacement, and
:func:`seed_set` keeps one of the two seed sets (the first or the second half of each family's seeds), so that
every claim and finding is read on each set with the same code that reads it on a redraw.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np

from gptd3.evaluation.metrics import bootstrap_ci, median_or_none, settled_fraction
from gptd3.evaluation.scores import summarise

T = TypeVar("T")

Pick = Callable[[list[str]], Sequence[int]]
"""Which runs a replicate keeps: from the names of a node's runs (one per trained policy, in order: ``td3_1_s3``,
or a seed's number), the indices of the runs it holds, repeats allowed."""

SEED_SETS = ("A", "B")
"""The two seed sets every verdict is also judged on (:func:`seed_set`)."""

_SEED_SUFFIX = re.compile(r"_s\d+$")


class bootstrap:  # noqa: N801 (a Pick, named as the functions that make the others)
    """A bootstrap redraw: as many runs as the node has, drawn with replacement from ``rng`` (which also redraws
    the intervals a redrawn node recomputes)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, names: list[str]) -> Sequence[int]:
        return self.rng.integers(0, len(names), len(names))


def seed_set(which: str) -> Pick:
    """Seed set ``which`` of :data:`SEED_SETS`: of each family's runs in a node (the names without their ``_s<seed>``
    suffix; a node of seed numbers is one family), set A keeps the first half of the family's seed list and set B
    the rest (``n // 2`` and ``n - n // 2`` of its ``n`` seeds: seeds 0-9 and 10-19 of 0-19). A family with one
    run keeps it in both (a classical controller)."""
    if which not in SEED_SETS:
        raise ValueError(f"seed set: expected one of {', '.join(SEED_SETS)}, got {which!r}")

    def pick(names: list[str]) -> list[int]:
        fams: dict[str, list[int]] = {}
        for i, name in enumerate(names):
            fams.setdefault("" if name.isdigit() else _SEED_SUFFIX.sub("", name), []).append(i)
        out = []
        for members in fams.values():
            half = len(members) // 2
            out += members if len(members) < 2 else members[:half] if which == "A" else members[half:]
        return sorted(out)

    return pick


CI_RESAMPLES = 100
"""Resamples of the interval recomputed inside a replicate (the stages' own intervals use 10 000)."""


def _ci95(values: list[float], rng: np.random.Generator) -> list[float]:
    x = np.asarray(values, dtype=float)
    if len(x) < 2:
        return [float(x[0]), float(x[0])] if len(x) else [float("nan"), float("nan")]
    boots = np.median(x[rng.integers(0, len(x), (CI_RESAMPLES, len(x)))], axis=1)
    lo, hi = np.quantile(boots, [0.025, 0.975])
    return [float(lo), float(hi)]


def _redrawn_settling(node: dict, pick: Pick) -> dict:
    groups: dict[str, list[int]] = {}
    for i, name in enumerate(node["runs"]):
        groups.setdefault(str(name), []).append(i)
    if len(groups) < 2:
        return node
    members = list(groups.values())
    idx = [i for g in pick(list(groups)) for i in members[g]]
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


def _redrawn_seeds(node: dict, pick: Pick) -> dict:
    keys = _per_seed_lists(node)
    n = len(node["seeds"])
    if n < 2 or not keys:
        return node
    idx = pick([str(x) for x in node["seeds"]])
    # a seed set's interval is the one the stage computes on those seeds (a redraw's, a cheaper one)
    ci = (lambda v: _ci95(v, pick.rng)) if isinstance(pick, bootstrap) else bootstrap_ci
    out = {**node, "seeds": [node["seeds"][i] for i in idx]}
    for k in keys:
        vals = [float(node[k][i]) for i in idx]
        out[k] = vals
        if f"{k}_median" in node:
            out[f"{k}_median"] = float(np.median(vals))
        if f"{k}_ci95" in node:
            out[f"{k}_ci95"] = ci(vals)
    return out


def _redrawn_score(node: dict, pick: Pick) -> dict:
    names = list(node["steps"])
    if len(names) < 2:
        return node
    idx = list(pick(names))
    unique = len(set(idx)) == len(idx)
    steps = {names[i] if unique else f"{names[i]}#{j}": node["steps"][names[i]] for j, i in enumerate(idx)}
    return {**node, **summarise(steps, node["bounds"], node["horizon"])}


def _resampled(node: dict, pick: Pick) -> dict | None:
    """The redrawn copy of one node, or None where the node is not one :func:`resample_metrics` redraws."""
    if isinstance(node.get("settling_steps"), list) and isinstance(node.get("runs"), list):
        return _redrawn_settling(node, pick)
    if isinstance(node.get("steps"), dict) and isinstance(node.get("bounds"), list) and "horizon" in node:
        return _redrawn_score(node, pick)
    if isinstance(node.get("seeds"), list) and len(node["seeds"]) > 1 and _per_seed_lists(node):
        return _redrawn_seeds(node, pick)
    return None


def _plan(tree: Any, path: tuple = ()) -> list[tuple]:
    """Paths (keys from the root, parents before children) of every node a replicate redraws."""
    out = []
    if isinstance(tree, dict):
        if _resampled(tree, bootstrap(np.random.default_rng(0))) is not None:
            out.append(path)
        for k, v in tree.items():
            out += _plan(v, (*path, k))
    elif isinstance(tree, list):
        for i, v in enumerate(tree):
            out += _plan(v, (*path, i))
    return out


def replicate_fn(tree: Any) -> Callable[[np.random.Generator | Pick], Any]:
    """A function drawing replicates of ``tree``: given a generator, a bootstrap replicate (:func:`bootstrap`);
    given a :data:`Pick`, the tree on the runs it picks (e.g. :func:`seed_set`). It finds the nodes to redraw once
    and then copies only the containers on the way to them, sharing everything else with ``tree`` (read-only)."""
    plan = _plan(tree)

    def draw(how: np.random.Generator | Pick) -> Any:
        pick = bootstrap(how) if isinstance(how, np.random.Generator) else how
        root = _copy(tree)
        for path in plan:
            parent = root
            for key in path[:-1]:
                parent[key] = _copy(parent[key])
                parent = parent[key]
            if not path:
                root = _resampled(root, pick)
            else:
                parent[path[-1]] = _resampled(parent[path[-1]], pick)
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
