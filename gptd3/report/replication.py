"""Do the verdicts replicate? The bootstrap's flip probabilities beside what the run's two seed sets show.

Every claim and finding is judged on all seeds (its verdict, with the share of bootstrap redraws of those seeds
that flip it) and on each of two seed sets (:func:`gptd3.report.runs.seed_sets`: set A, the first half of each
family's seed list, and set B, the rest). The bootstrap resamples the seeds the run has; the second set is a
draw of seeds the first never saw, the test that the bootstrap can only estimate.

* A **decided** claim (judged, flipping on at most :data:`gptd3.report.runs.UNDECIDED_ABOVE` of the redraws) is
  *contradicted* when its verdicts on set A and set B differ; a **stable** finding (decided, and concluding
  something) is *contradicted* when its conclusions on the two sets differ. A claim or finding whose numbers
  cannot be read on a set (``"error"``: a comparison a set lacks the seeds for) is *unreadable*, not counted.
* The bootstrap **expects** as many contradictions as the flip probabilities of the decided readings sum to
  (each is the chance that a redraw reads it otherwise).
* **Which to trust**: the bootstrap, where the second set contradicts no more decided readings than it expects;
  the seed sets, where it contradicts more (the bootstrap then understates how much the seeds move the
  verdicts, and its "decided" is too confident). A set holds half the seeds, so it flips more often than a
  redraw of all of them: a count within the bootstrap's expectation is the stronger statement.
"""

from __future__ import annotations

from collections.abc import Callable

from gptd3.report.findings import Reading
from gptd3.report.runs import Run, decided, set_seeds


def _compare(sets: dict) -> str:
    a, b = sets["A"], sets["B"]
    if "error" in (a, b):
        return "unreadable"
    return "same" if a == b else "contradicted"


def replication(claims: list[dict], readings: dict[Callable, Reading], run: Run) -> dict:
    """What the seed sets show beside the bootstrap: the decided claims and stable findings, which of them set B
    contradicts and which cannot be read on a set, the contradictions the bootstrap expects, which to trust
    (module docstring) and the seeds of each set (the default TD3_1's)."""
    claim_rows = [c for c in claims if isinstance(c["held"], bool) and c["decided"] and "seed_sets" in c]
    stable = {
        f.__name__: r for f, r in readings.items() if r.conclusion and r.flip is not None and decided(r.flip) and r.sets
    }
    c_state = {c["id"]: _compare(c["seed_sets"]) for c in claim_rows}
    f_state = {n: _compare(r.sets) for n, r in stable.items()}
    expected = sum(c["flip_probability"] or 0.0 for c in claim_rows) + sum(r.flip for r in stable.values())
    contradicted = [c["claim"] for c in claim_rows if c_state[c["id"]] == "contradicted"]
    reversed_ = [n for n, s in f_state.items() if s == "contradicted"]
    observed = len(contradicted) + len(reversed_)
    return {
        "n_claims": len(claim_rows),
        "n_findings": len(stable),
        "contradicted_claims": contradicted,
        "contradicted_findings": reversed_,
        "contradicted": contradicted + [f"finding {n}" for n in reversed_],
        "unreadable": sum(s == "unreadable" for s in (*c_state.values(), *f_state.values())),
        "observed": observed,
        "expected": expected,
        "trust": "bootstrap" if observed <= expected else "seed sets",
        "seeds": set_seeds(list(run.stage1["seeds"])),
    }
