"""The report's findings beyond the paper, in order, and how firmly one run supports each.

A finding (:mod:`gptd3.report.tracking_findings`, :mod:`gptd3.report.evaluation_findings`) is
``(run) -> Finding``: the numbers its sentence shows and what it concludes, as short labels; its bullet is the
macro of its name in ``reports/templates/findings.md.j2``. :func:`readings` redraws the seeds (bootstrap
replicates of the run, :func:`gptd3.report.runs.replicates`) and computes each finding's conclusion again on
every replicate: the share of redraws whose conclusion differs is the finding's flip probability, shown beside
it, and a finding that flips in more than 10 % of redraws is worded as undecided at the seeds it rests on. The
numbers a finding shows move with every redraw, and so may which entries it lists; only what it concludes
counts, so rewording a finding leaves its stability alone. A finding that only states numbers concludes nothing
(``{}``), and no redraw changes it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

from gptd3.evaluation.resample import flip_probability
from gptd3.report.environment import macros
from gptd3.report.evaluation_findings import (
    adaptation,
    classical_formation,
    generalisation,
    hardest_formation,
    reachability,
    residual,
    robustness,
    validation,
)
from gptd3.report.runs import Run, decided, replicates, seed_sets
from gptd3.report.tracking_findings import (
    Finding,
    best_learned,
    kanayama_vs_td3_1,
    learned_vs_kanayama,
    model_based,
    training_dynamics,
    value_of_gp,
)

FINDINGS: tuple[Callable[[Run], Finding | None], ...] = (
    kanayama_vs_td3_1,
    model_based,
    training_dynamics,
    best_learned,
    learned_vs_kanayama,
    value_of_gp,
    residual,
    classical_formation,
    generalisation,
    reachability,
    validation,
    robustness,
    hardest_formation,
    adaptation,
)
"""Every finding of the report, in order: ``(run) -> Finding`` (None where it does not apply); its bullet is the
macro of its name in ``findings.md.j2``."""

SEEDS = {
    training_dynamics: "variants",
    best_learned: "learned",
    value_of_gp: "nominal",
    residual: "paired",
    classical_formation: "td3_2",
    hardest_formation: "td3_2",
}
"""The findings that do not rest on the default TD3_1's seeds, and what they rest on (``findings.md.j2``'s
``seeds`` macro names it)."""


def seeds_of(finding: Callable[[Run], Finding | None], run: Run) -> str:
    """The seeds ``finding`` compares, as the undecided wording names them: the default TD3_1's, unless it
    reads the variants, an ablation or the formation learners."""
    ab = run.cfg.evaluate.ablations
    n = {
        "td3_1": len(run.stage1["seeds"]),
        "variants": len(run.cfg.stage1.variant_seeds),
        "nominal": len(ab.nominal_seeds),
        "paired": len(ab.no_action_seeds),
        "td3_2": len(run.stage2["seeds"]),
    }
    return macros("findings.md.j2").seeds(SEEDS.get(finding, "td3_1"), n)


class Reading(NamedTuple):
    """One finding of a run as the report states it: its bullet, its conclusion and the share of seed redraws on
    which the conclusion differs (None: nothing was redrawn)."""

    text: str
    conclusion: dict
    flip: float | None
    sets: dict | None = None
    """Its conclusion on each seed set (:func:`gptd3.report.runs.seed_sets`; ``"error"`` where a set lacks its
    numbers)."""


def conclusion_of(finding: Callable[[Run], Finding | None], run: Run) -> dict | str | None:
    """What ``finding`` concludes on ``run`` (None where it does not apply, ``"error"`` where its numbers cannot
    be read there, as on a replicate that lost a seed a comparison needs)."""
    try:
        f = finding(run)
    except (KeyError, TypeError, ValueError, ZeroDivisionError, IndexError):
        return "error"
    return f and f.conclusion


def bullet(finding: Callable[[Run], Finding | None], f: Finding, stability: dict | None = None) -> str:
    """The Markdown bullet of ``f``, a result of ``finding``: its macro in ``findings.md.j2`` with the stability
    (:func:`stability`; None: the bullet alone)."""
    return getattr(macros("findings.md.j2"), finding.__name__)(f.facts, f.conclusion, stability)


def stability(flip: float | None, seeds: str) -> dict | None:
    """How a finding's bullet states its stability: the share of redraws that change its conclusion and that keep
    it, whether it is decided (:func:`gptd3.report.runs.decided`) and ``seeds``, what it rests on (None where
    nothing was redrawn: the bullet then says nothing of its stability)."""
    if flip is None:
        return None
    return {"flip": flip, "holds": 1 - flip, "decided": decided(flip), "seeds": seeds}


def readings(
    run: Run, reps: list[Run] | None = None, sets: dict[str, Run] | None = None
) -> dict[Callable[[Run], Finding | None], Reading]:
    """Each finding the run has -> its bullet, its conclusion, the share of seed redraws (``reps``: replicates
    of ``run``, default :func:`gptd3.report.runs.replicates`) on which that conclusion differs, and its
    conclusion on each seed set (``sets``, default :func:`gptd3.report.runs.seed_sets`)."""
    reps = replicates(run) if reps is None else reps
    sets = seed_sets(run) if sets is None else sets
    out = {}
    for finding in FINDINGS:
        f = finding(run)
        if f:
            flip = flip_probability(lambda r, fn=finding: conclusion_of(fn, r), reps, f.conclusion)
            text = bullet(finding, f, stability(flip, seeds_of(finding, run)))
            out[finding] = Reading(text, f.conclusion, flip, {w: conclusion_of(finding, s) for w, s in sets.items()})
    return out


def findings(run: Run, reps: list[Run] | None = None, sets: dict[str, Run] | None = None) -> list[str]:
    """Every finding bullet of the report, in order, each with its stability under a redraw of the seeds
    (:func:`readings`)."""
    return [r.text for r in readings(run, reps, sets).values()]
