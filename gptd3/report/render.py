"""``reports/REPORT.md`` and the README's results section, rendered from one run's metrics only.

Every number is formatted from ``reports/metrics/*.json`` (and the resolved configuration of the same run).
The documents are Jinja2 templates in ``reports/templates/``: headings, sentences, the tables and their layout;
this module gives them the run and every number, ratio and comparison they show beyond a lookup (the claims
table of :mod:`gptd3.report.claims`, the findings of :mod:`gptd3.report.findings`, the sections' rows of
:mod:`gptd3.report.tables`), computed here, so that the templates only word and format. A template that reads a
name the context lacks fails to render. The report stage (``08_report``) writes both documents, so a wording
change re-renders in seconds; a test re-renders the committed report from the committed metrics and compares it
character for character.

``python -m gptd3.report.render`` copies the generated results section into README.md (``make readme``).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from gptd3.core.paths import STAGES
from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.report import tables
from gptd3.report.budget import budget_view, causes_view
from gptd3.report.environment import ENVIRONMENT, TEMPLATES, macros, render
from gptd3.report.evaluation_findings import state_gp_finding
from gptd3.report.findings import bullet, readings
from gptd3.report.replication import replication
from gptd3.report.runs import ALT_PLANT, STAGE_METRICS, Run, replicates, seed_sets

__all__ = ["ENVIRONMENT", "TEMPLATES", "render"]
"""The templates' environment and location (:mod:`gptd3.report.environment`), re-exported beside the documents
they render."""


def kinematic_column(claims: list[dict]) -> bool:
    """Whether the claims table has the kinematic plant's column (some claim was judged there)."""
    return any(c.get(ALT_PLANT) for c in claims)


def plant_change(claims: list[dict], plant: str) -> dict | None:
    """What the change from the kinematic plant to ``plant`` does to the claims: how many read a true-plant metric
    and those whose verdict differs between the plants (None where none reads one)."""
    reading = [c for c in claims if c.get(ALT_PLANT) and not c[ALT_PLANT]["same"]]
    if not reading:
        return None
    flipped = [c for c in reading if c[ALT_PLANT]["held"] != c["held"]]
    return {"n_reading": len(reading), "n_claims": len(claims), "flipped": flipped, "plant": plant}


def plant_change_text(claims: list[dict], plant: str) -> str:
    """:func:`plant_change` in words (``claims.md.j2``'s ``plant_change``; "" where no claim reads the plant)."""
    return macros("claims.md.j2").plant_change(plant_change(claims, plant))


def claims_markdown(claims: list[dict]) -> str:
    """The claims table in Markdown, as the README shows it (for the report notebook)."""
    return macros("claims.md.j2").claims_table(claims, kinematic_column(claims))


def timings_view(t: dict) -> dict:
    """``timings.json`` as the timings table reads it: each stage's seconds, then the totals."""
    return {
        "stages": {k: v for k, v in t.items() if k not in ("total", "total_minutes")},
        "total": t["total"],
        "total_minutes": t["total_minutes"],
    }


def timings_markdown(t: dict) -> str:
    """The timings table in Markdown (for the report notebook)."""
    return macros("claims.md.j2").timings_table(timings_view(t))


def not_held_markdown(claims: list[dict]) -> str:
    """The claims that did not hold, with what the numbers show, as a Markdown list (for the report notebook)."""
    return macros("claims.md.j2").not_held([c for c in claims if c["held"] is False])


def results_context(run: Run, claims: list[dict], timings: dict) -> dict:
    """What ``results.md.j2`` shows: the run, the claims table, the plant paragraph and the timings."""
    return {
        "run": run,
        "cfg": run.cfg,
        "selection": run.stage1.get("train_dynamics"),
        "claims": claims,
        "kinematic_column": kinematic_column(claims),
        "plant_change": plant_change(claims, run.cfg.plant.backend),
        "timings": timings_view(timings),
        "machine": tables.machine(run, STAGE_METRICS),
    }


def render_results(run: Run, claims: list[dict], timings: dict) -> str:
    """The README's results section (copied there between markers by ``make readme``)."""
    return render("results.md.j2", results_context(run, claims, timings))


def report_context(
    run: Run,
    claims: list[dict],
    timings: dict,
    previous: list[dict] | None = None,
    reps: list[Run] | None = None,
    sets: dict[str, Run] | None = None,
    sweeps: dict | None = None,
) -> dict:
    """What ``report.md.j2`` shows: the results section's context, the rows of the run's tables and the numbers of
    its sentences (:mod:`gptd3.report.tables`; None for a section the run has no metrics for), the findings,
    what the seed sets show beside the bootstrap (:func:`gptd3.report.replication.replication`) and the committed
    budget and candidate sweeps (``sweeps``: :func:`gptd3.report.budget.load_sweeps`; None: none committed)."""
    s1 = run.stage1
    read = readings(run, replicates(run) if reps is None else reps, seed_sets(run) if sets is None else sets)
    gen = run.evaluate["generalisation"]
    sg = state_gp_finding(run)
    return {
        **results_context(run, claims, timings),
        "starts": STARTS,
        "backends": tables.BACKENDS,
        "previous": previous_context(claims, previous) if previous else None,
        "motors": tables.motors(run),
        "gp_table": tables.gp_table(run),
        "stage1_rows": tables.settling_rows(run, s1, tables.stage1_families(s1)),
        "ablation_rows": tables.settling_rows(
            run, run.evaluate["stage1_ablations"], list(run.evaluate["stage1_ablations"])
        ),
        "dynamics": tables.dynamics(run),
        "collisions": tables.collisions(run),
        "infeasible": gen.get("infeasible", {"gp": {}, "plant": {}}),
        "reachability": tables.reachability(run),
        "robustness": tables.robustness(run),
        "adapt": tables.adapt(run),
        "setting": tables.setting(run.cfg),
        "state_gp": tables.state_gp(run),
        "state_gp_finding": bullet(state_gp_finding, sg) if sg else "",
        "findings": [r.text for r in read.values()],
        "replication": replication(claims, read, run),
        "not_held": [c for c in claims if c["held"] is False],
        "budget": budget_view(sweeps) if sweeps else None,
        "causes": causes_view(sweeps) if sweeps else None,
    }


def render_report(
    run: Run,
    claims: list[dict],
    timings: dict,
    previous: list[dict] | None = None,
    reps: list[Run] | None = None,
    sets: dict[str, Run] | None = None,
    sweeps: dict | None = None,
) -> str:
    """``reports/REPORT.md``."""
    return render("report.md.j2", report_context(run, claims, timings, previous, reps, sets, sweeps))


PREVIOUS = "previous run on the torque-limited plant"
"""What the report calls the run whose claims ``reports/previous/torque_limited/`` keeps."""


def previous_context(claims: list[dict], previous: list[dict]) -> dict:
    """Every claim's row with its row in a previous run (``old``, None where it was not judged) and the
    claims whose verdict changed."""
    old = {c["id"]: c for c in previous}
    rows = [{**c, "old": old.get(c["id"])} for c in claims]
    return {"label": PREVIOUS, "rows": rows, "changed": [c for c in rows if c["old"] and c["old"]["held"] != c["held"]]}


def stage_timings(run: Run) -> dict:
    """Wall time of each stage as recorded in its metrics file (the stage's work, without kernel start): the
    stages of :data:`gptd3.core.paths.STAGES` before the report, each of which writes one of ``STAGE_METRICS``,
    in order."""
    t = {stage: float(getattr(run, name)["wall_seconds"]) for stage, name in zip(STAGES, STAGE_METRICS, strict=False)}
    t["total"] = round(sum(t.values()), 1)
    t["total_minutes"] = round(t["total"] / 60, 1)
    return t


def sync_readme(readme: str = "README.md", results: str = "reports/results.md") -> bool:
    """Copy the generated results section into README.md between its markers. Returns True if changed."""
    text = Path(readme).read_text()
    body = Path(results).read_text()
    pattern = re.compile(r"(<!-- results:start -->\n)(.*?)(<!-- results:end -->)", re.S)
    if not pattern.search(text):
        raise ValueError(f"{readme}: no <!-- results:start --> ... <!-- results:end --> markers")
    new = pattern.sub(lambda m: m.group(1) + body + m.group(3), text)
    if new != text:
        Path(readme).write_text(new)
    return new != text


if __name__ == "__main__":
    changed = sync_readme()
    print("README.md results section " + ("updated" if changed else "already up to date"))
    sys.exit(0)
