"""Stage 08 ``report``: the claims table, ``reports/REPORT.md``, the README's results section and the
stage wall times, rendered from the metrics of stages 01-07 (seconds, no training or evaluation)."""

from __future__ import annotations

import json

import pandas as pd

from gptd3.core.config import Config
from gptd3.core.io import atomic_path, write_json
from gptd3.core.paths import Paths, find_repo
from gptd3.report.budget import load_sweeps
from gptd3.report.claims import judge_both, summary
from gptd3.report.headline import headline
from gptd3.report.render import render_report, render_results, stage_timings
from gptd3.report.runs import STAGE_METRICS, Run, replicates, seed_sets
from gptd3.stages.common import StageResult


def load_run(cfg: Config, paths: Paths) -> Run:
    """The metrics of stages 01-07 in ``paths`` with the configuration they were run with."""
    return Run(
        **{name: paths.read_metric(name) for name in STAGE_METRICS}, cfg=cfg, state_gp=paths.read_metric("state_gp")
    )


PREVIOUS_CLAIMS = "reports/previous/torque_limited/claims.json"
"""The claims of the last run on the torque-limited plant, kept for the report's before / after table."""


def previous_claims() -> list[dict] | None:
    """The kept claims of the previous run (in the repository), or None where the file is absent."""
    path = find_repo() / PREVIOUS_CLAIMS
    return json.loads(path.read_text())["claims"] if path.is_file() else None


def run(cfg: Config, paths: Paths) -> StageResult:
    """Judge every claim, write claims.json, the headline (DVC's metrics), timings.json, REPORT.md and
    results.md."""
    r = load_run(cfg, paths)
    reps = replicates(r)  # one set of seed redraws for the claims and the findings
    sets = seed_sets(r)  # the two seed sets every claim and finding is also judged on
    claims = judge_both(r, reps, sets)
    timings = stage_timings(r)
    verdicts = {"profile": cfg.profile, "claims": claims, "summary": summary(claims)}
    write_json(paths.metric("claims"), verdicts)
    write_json(paths.headline, headline({**{n: getattr(r, n) for n in STAGE_METRICS}, "claims": verdicts}))
    write_json(paths.metric("timings"), timings)
    for target, text in (
        (paths.reports / "REPORT.md", render_report(r, claims, timings, previous_claims(), reps, sets, load_sweeps())),
        (paths.reports / "results.md", render_results(r, claims, timings)),
    ):
        with atomic_path(target) as tmp:
            tmp.write_text(text)
    table = pd.DataFrame([{k: c[k] for k in ("claim", "paper", "ours", "held", "seeds")} for c in claims])
    return StageResult({"claims": claims, "timings": timings}, {"claims": table}, {}, 0.0)
