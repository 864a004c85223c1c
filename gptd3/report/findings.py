"""The report's findings beyond the paper, in order, and how firmly one run supports each.

A finding (:mod:`gptd3.report.tracking_findings`, :mod:`gptd3.report.evaluation_findings`) is
``(run) -> Finding``: the numbers its sentence shows and what it concludes, as short labels; its bullet is the
macro of its name in ``reports/templates/findings.md.j2``. :func:`readings` redraws the seeds (bootstrap
replicates of the run, :func:`gptd3.report.runs.replicates`) and reads each finding again on every replicate
with its numbers blanked (:func:`wording`): the share of redraws whose reading differs is the finding's flip
probability, shown beside it, and a finding that flips in more than 10 % of redraws is worded as undecided at
the seeds it rests on.
"""

from __future__ import annotations

import re
from collections.abc import Callable

import jinja2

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
from gptd3.report.runs import UNDECIDED_ABOVE, Run, decided, replicates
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


_NUMBER = re.compile(r"[-+−]?\d[\d,.]*(?:\s*%)?")
_TITLE = re.compile(r"^\* \*\*(.+?)\*\*\s*")


def wording(text: str) -> str:
    """A finding with its numbers blanked: what it concludes (which is larger, which one, whether)."""
    return _NUMBER.sub("#", text)


def _reading(finding: Callable[[Run], Finding | None], run: Run) -> str:
    try:
        f = finding(run)
        return wording(bullet(finding, f)) if f else ""
    except (KeyError, TypeError, ValueError, ZeroDivisionError, IndexError, jinja2.UndefinedError):
        return "error"


def with_stability(text: str, flip: float, seeds: str) -> str:
    """A finding bullet with the share of seed redraws that change its reading; above
    :data:`gptd3.report.runs.UNDECIDED_ABOVE` it is worded as undecided at ``seeds`` (what the finding rests on,
    e.g. "10 TD3_1 seeds"), not as a conclusion. The report words this in ``findings.md.j2``'s ``bullet``; kept
    for tests/test_resample.py until the next change reads a finding's conclusion instead of its text."""
    if flip <= UNDECIDED_ABOVE:
        return f"{text} *(Its reading holds in {1 - flip:.0%} of seed redraws.)*"
    m = _TITLE.match(text)
    title, rest = (m.group(1), text[m.end() :]) if m else ("This finding", text.removeprefix("* "))
    return (
        f"* **{title.rstrip('.')}: undecided at {seeds}.** Its reading changes in {flip:.0%} of seed "
        f"redraws, so what this run shows is not a conclusion: {rest}"
    )


def readings(
    run: Run, reps: list[Run] | None = None
) -> dict[Callable[[Run], Finding | None], tuple[str, float | None]]:
    """Each finding the run has -> its bullet (without its stability) and the share of seed redraws (``reps``:
    replicates of ``run``, default :func:`gptd3.report.runs.replicates`) on which its reading (:func:`wording`)
    changes."""
    reps = replicates(run) if reps is None else reps
    out = {}
    for finding in FINDINGS:
        f = finding(run)
        if f:
            text = bullet(finding, f)
            out[finding] = (text, flip_probability(lambda r, fn=finding: _reading(fn, r), reps, wording(text)))
    return out


def findings(run: Run, reps: list[Run] | None = None) -> list[str]:
    """Every finding bullet of the report, in order, each with its stability under a redraw of the seeds
    (:func:`readings`)."""
    return [
        bullet(finding, finding(run), stability(flip, seeds_of(finding, run)))
        for finding, (_, flip) in readings(run, reps).items()
    ]
