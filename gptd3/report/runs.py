"""One pipeline run as the report reads it: its metrics and configuration, redrawn over its seeds, and read on
another true plant.

A claim's verdict and a finding's conclusion are values computed from a :class:`Run`; how firmly the run
supports them is the share of bootstrap redraws of its seeds (:func:`replicates`) on which they come out
otherwise; whether they replicate is what they are on each of its two seed sets (:func:`seed_sets`); and
whether they depend on the physics is what they are on the same run read as if the kinematic plant had been its
true plant (:func:`on_plant`).
"""

from __future__ import annotations

from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np

from gptd3.core.config import Config
from gptd3.evaluation.resample import SEED_SETS, replicate_fn, seed_set

STAGE_METRICS = ("data", "gp", "stage1", "stage2", "evaluate", "adapt")
"""The metrics files of the stages a :class:`Run` holds (``reports/metrics/<name>.json``)."""


@dataclass(frozen=True)
class Run:
    """The metrics of one pipeline run and the configuration they were produced with."""

    data: dict
    gp: dict
    stage1: dict
    stage2: dict
    evaluate: dict
    adapt: dict
    cfg: Config
    state_gp: dict | None = None
    """Stage 07's metrics (the state-aware GP), where the run has them; no claim reads them."""

    def get(self, path: str) -> Any:
        """A value by dotted path, e.g. ``stage1.td3_1.origin.gp.settling_step_median``. A key may hold dots
        itself (``adapt.controllers.motor_one_0.7``): the shortest key that exists is taken at each level."""
        first, *rest = path.split(".")
        node: Any = getattr(self, first)
        i = 0
        while i < len(rest):
            for j in range(i + 1, len(rest) + 1):
                key = ".".join(rest[i:j])
                if isinstance(node, dict) and key in node:
                    node, i = node[key], j
                    break
            else:
                raise KeyError(f"{path}: no key {rest[i]!r}")
        return node

    def has(self, path: str) -> bool:
        try:
            self.get(path)
        except (KeyError, TypeError, AttributeError):
            return False
        return True


REPLICATES = 100
"""Bootstrap redraws of the seeds behind every flip probability (a resolution of 1 %)."""
UNDECIDED_ABOVE = 0.10
"""A verdict or finding whose reading flips in more than this share of seed redraws is undecided."""


def replicates(run: Run, n: int = REPLICATES, seed: int = 0) -> list[Run]:
    """``n`` bootstrap replicates of ``run`` over its seeds (:func:`gptd3.evaluation.resample.resample_metrics`),
    seeded so that the report renders the same every time."""
    rng = np.random.default_rng(seed)
    draw = {k: replicate_fn(getattr(run, k)) for k in STAGE_METRICS}
    return [Run(**{k: draw[k](rng) for k in STAGE_METRICS}, cfg=run.cfg) for _ in range(n)]


def seed_sets(run: Run) -> dict[str, Run]:
    """The run read on each of its two seed sets (:func:`gptd3.evaluation.resample.seed_set`): ``{"A": the first
    half of each family's seeds, "B": the second half}``, every summary recomputed from that half's runs."""
    draw = {k: replicate_fn(getattr(run, k)) for k in STAGE_METRICS}
    return {w: Run(**{k: draw[k](seed_set(w)) for k in STAGE_METRICS}, cfg=run.cfg) for w in SEED_SETS}


def set_seeds(seeds: list) -> dict[str, list]:
    """A family's seed list split as :func:`seed_sets` splits it: ``{"A": first half, "B": the rest}``."""
    half = len(seeds) // 2
    return {"A": list(seeds[:half]), "B": list(seeds[half:])} if len(seeds) > 1 else {"A": seeds, "B": seeds}


def decided(flip: float | None) -> bool:
    """Whether a reading that changes on ``flip`` of the seed redraws is a conclusion (None: nothing to redraw)."""
    return flip is None or flip <= UNDECIDED_ABOVE


SEED_FACTOR_CAP = 20.0
"""Past this many times its seeds, :func:`seeds_to_decide` says only "more than" (the estimate sits on the
threshold, and no practical number of seeds would decide it)."""


def seeds_to_decide(flip: float | None) -> dict | None:
    """How many times the seeds an undecided reading rests on would decide it (None for a decided one).

    A normal approximation: a reading whose statistic sits ``d`` from its threshold, with a per-seed spread
    ``s``, flips on a redraw of ``n`` seeds with probability ``Phi(-d sqrt(n) / s)``; so ``z = Phi^-1(1 - flip)``
    grows as ``sqrt(n)``, and ``(z_target / z)^2`` times the seeds bring the flip probability down to
    :data:`UNDECIDED_ABOVE`, if the estimate and its spread stay where they are. Returns ``{"factor": that
    multiple, "beyond": whether it exceeds :data:`SEED_FACTOR_CAP` (or the flip is a coin toss)}``.
    """
    if decided(flip):
        return None
    z = NormalDist().inv_cdf(1.0 - flip) if flip < 0.5 else 0.0
    target = NormalDist().inv_cdf(1.0 - UNDECIDED_ABOVE)
    factor = (target / z) ** 2 if z > 0 else float("inf")
    return {"factor": min(factor, SEED_FACTOR_CAP), "beyond": factor > SEED_FACTOR_CAP}


ALT_PLANT = "kinematic"
"""The second true plant every claim is also judged on when the run's true plant is the physics."""


def _swap(node: Any, backend: str) -> Any:
    """A copy of a metrics tree where every mapping holding both ``plant`` and ``backend`` has the
    ``backend`` entry as its ``plant``."""
    if isinstance(node, dict):
        out = {k: _swap(v, backend) for k, v in node.items()}
        if "plant" in out and backend in out:
            out["plant"] = out[backend]
        return out
    return [_swap(v, backend) for v in node] if isinstance(node, list) else node


def on_plant(run: Run, backend: str = ALT_PLANT) -> Run:
    """The same run read as if ``backend`` had been its true plant: every claim that reads a true-plant
    metric then reads that backend's (the GP models, data and training are the same)."""
    return Run(**{k: _swap(getattr(run, k), backend) for k in STAGE_METRICS}, cfg=run.cfg)
