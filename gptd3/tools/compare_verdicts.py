"""Do two runs reach the same conclusions? ``python -m gptd3.tools.compare_verdicts ROOT_A ROOT_B``.

Where :mod:`gptd3.tools.compare_metrics` lists every number that moved, this says whether what the report
concludes moved: for a rerun on another machine, or on other seeds, against the committed run
(``git archive HEAD reports | tar -x -C /tmp/committed`` gives the committed run a root of its own).

* **Claims** (each root's ``reports/metrics/claims.json``): a claim whose verdict (held / not held) differs
  while both runs call it decided (it flips on at most :data:`gptd3.report.runs.UNDECIDED_ABOVE` of the seed
  redraws) is *contradicted*; one decided in only one of the runs, or undecided in both with another
  lean, is listed as such.
* **Findings** (recomputed from each root's metrics with ``--params``' default profile): a finding whose
  conclusion (the labels :mod:`gptd3.report.findings` computes, not its text: other numbers, or another list of
  the conditions it names, leave it alone) differs while both runs call it decided is *reversed*; otherwise a
  different conclusion is listed as undecided in one run.

Prints one line per claim and finding that differs, with both conclusions and texts of a finding that reads
otherwise;
exits 0 when nothing is contradicted or reversed, 1 when something is, 2 when a root lacks metrics.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gptd3.core.config import load_config
from gptd3.core.paths import Paths
from gptd3.report.findings import Reading, readings
from gptd3.report.runs import UNDECIDED_ABOVE
from gptd3.stages.report import load_run


def _decided(flip: float | None) -> bool:
    return flip is not None and flip <= UNDECIDED_ABOVE


def claim_changes(a: list[dict], b: list[dict]) -> tuple[list[str], int]:
    """Lines for the claims whose verdicts differ between two ``claims.json`` lists, and how many of them
    are contradicted (decided in both, held in one and not in the other)."""
    theirs = {c["id"]: c for c in b}
    lines, contradicted = [], 0
    for c in a:
        d = theirs.get(c["id"])
        if d is None:
            lines.append(f"claim {c['id']}: only in the first run")
            continue
        both = c["decided"] and d["decided"]
        if c["held"] == d["held"] and c["decided"] == d["decided"]:
            continue
        if both:
            contradicted += 1
            kind = "CONTRADICTED"
        elif c["held"] == d["held"]:
            kind = "decided in one run only, same lean"
        else:
            kind = "decided in one run only" if (c["decided"] or d["decided"]) else "undecided in both, other lean"
        lines.append(
            f"claim {c['id']}: {kind}: held {c['held']} / {d['held']}, flip {c['flip_probability']} / "
            f"{d['flip_probability']}"
        )
    return lines, contradicted


def finding_changes(a: dict[str, Reading], b: dict[str, Reading]) -> tuple[list[str], int]:
    """Lines for the findings that conclude otherwise in two runs (name -> :class:`gptd3.report.findings.Reading`),
    and how many of them are reversed (decided in both). A finding only one run has concludes nothing in the
    other."""
    lines, reversed_ = [], 0
    for name, r in a.items():
        other = b.get(name, Reading("", None, None))
        if r.conclusion == other.conclusion:
            continue
        both = _decided(r.flip) and _decided(other.flip)
        reversed_ += both
        kind = "REVERSED" if both else "reads otherwise, undecided in one run at least"
        lines += [
            f"finding {name}: {kind} (flip {r.flip} / {other.flip})",
            f"  first:  {json.dumps(r.conclusion, sort_keys=True)}: {r.text}",
            f"  second: {json.dumps(other.conclusion, sort_keys=True)}: {other.text}",
        ]
    return lines, reversed_


def _readings(root: Path, params: str) -> dict[str, Reading]:
    run = load_run(load_config(params, "default"), Paths(root))
    return {f.__name__: r for f, r in readings(run).items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root_a", type=Path)
    parser.add_argument("root_b", type=Path)
    parser.add_argument("--params", default="params.yaml", help="the params file both runs were made with")
    args = parser.parse_args(argv)
    claims = []
    for root in (args.root_a, args.root_b):
        path = Paths(root).metric("claims")
        if not path.is_file():
            print(f"{path}: missing (run the report stage on that run first)", file=sys.stderr)
            return 2
        claims.append(json.loads(path.read_text())["claims"])
    c_lines, contradicted = claim_changes(*claims)
    f_lines, reversed_ = finding_changes(_readings(args.root_a, args.params), _readings(args.root_b, args.params))
    print("\n".join(c_lines + f_lines))
    n_claims = sum(line.startswith("claim ") for line in c_lines)
    n_findings = sum(line.startswith("finding ") for line in f_lines)
    print(
        f"{n_claims} claims differ ({contradicted} contradicted), {n_findings} findings read differently "
        f"({reversed_} reversed)",
        file=sys.stderr,
    )
    return 1 if contradicted or reversed_ else 0


if __name__ == "__main__":
    sys.exit(main())
