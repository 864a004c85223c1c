"""The committed report says exactly what the committed metrics say."""

from __future__ import annotations

import json
import re

import pytest

from gptd3 import report


def _load(repo, name):
    return json.loads((repo / "reports" / "metrics" / f"{name}.json").read_text())


@pytest.fixture(scope="module")
def committed(repo):
    if not (repo / "reports" / "metrics" / "evaluate.json").is_file():
        pytest.fail("reports/metrics/evaluate.json is missing: run the default pipeline (dvc repro) and commit")
    return {n: _load(repo, n) for n in ("evaluate", "gp", "stage1", "stage2")}


def test_report_matches_metrics(repo, committed):
    ev, gp, s1, s2 = (committed[n] for n in ("evaluate", "gp", "stage1", "stage2"))
    assert (repo / "reports" / "REPORT.md").read_text() == report.render_report(ev, gp, s1, s2)
    assert (repo / "reports" / "results.md").read_text() == report.render_results(ev)


def test_claims_are_recomputed_from_stage_metrics(repo, committed):
    """Every claim row is what the stage metrics give (no number in evaluate.json was edited by hand)."""
    from gptd3.config import load_config

    ev = committed["evaluate"]
    cfg = load_config(repo / "params.yaml", ev["profile"])
    again = report.claims(committed["gp"], committed["stage1"], committed["stage2"], ev, cfg)
    assert again == ev["claims"]


def test_readme_shows_the_generated_results(repo, committed):
    readme = (repo / "README.md").read_text()
    m = re.search(r"<!-- results:start -->\n(.*?)<!-- results:end -->", readme, re.S)
    assert m, "README.md needs the generated results between <!-- results:start --> and <!-- results:end -->"
    assert m.group(1) == (repo / "reports" / "results.md").read_text()


def test_every_paper_claim_has_a_row(committed, paper_claim_ids):
    ids = {c["id"] for c in committed["evaluate"]["claims"]}
    assert paper_claim_ids <= ids, f"missing claim rows: {sorted(paper_claim_ids - ids)}"
    assert committed["evaluate"]["profile"] == "default"


def test_residual_finding_pairs_seeds_and_only_concludes_on_agreement():
    with_action = {"seeds": [0, 1, 2, 3], "e_c_reduction_pct": [13.0, 21.0, 1.5, 99.0]}
    mixed = {"seeds": [0, 1, 2], "e_c_reduction_pct": [10.0, 17.0, 2.5]}
    text = report.residual_finding(with_action, mixed)
    # seed 3 has no counterpart, so it must not enter the median (13.0, not 17.0)
    assert "median 13.0 % with" in text and "10.0 % without" in text
    assert "+3.0, +4.0, -1.0 percentage points" in text
    assert "3 seeds do not settle the question" in text
    worse = {"seeds": [0, 1, 2], "e_c_reduction_pct": [10.0, 17.0, 0.5]}
    assert "with the action input TD3_2 does better on every seed" in report.residual_finding(with_action, worse)
    better = {"seeds": [0, 1], "e_c_reduction_pct": [14.0, 22.0]}
    assert "without the action input TD3_2 does better on every seed" in report.residual_finding(with_action, better)
