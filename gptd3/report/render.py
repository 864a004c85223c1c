"""``reports/REPORT.md`` and the README's results section, rendered from one run's metrics only.

Every number is formatted from ``reports/metrics/*.json`` (and the resolved configuration of the same run).
The documents are Jinja2 templates in ``reports/templates/``: headings, fixed sentences, the tables and
their layout; this module gives them the run and what takes more than a lookup to say (the claims table,
the findings of :mod:`gptd3.report.findings`, sentences worded by the numbers). A template that reads a name the
context lacks fails to render. The report stage (``08_report``) writes both documents, so a wording change
re-renders in seconds; a test re-renders the committed report from the committed metrics and compares it
character for character.

``python -m gptd3.report.render`` copies the generated results section into README.md (``make readme``).
"""

from __future__ import annotations

import json
import re
import sys
from collections import Counter
from pathlib import Path

from gptd3.core.paths import STAGES
from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.report.environment import ENVIRONMENT, TEMPLATES, render
from gptd3.report.findings import SELECTED, findings, state_gp_finding
from gptd3.report.runs import STAGE_METRICS, Run

__all__ = ["ENVIRONMENT", "TEMPLATES", "render"]
"""The templates' environment and location (:mod:`gptd3.report.environment`), re-exported beside the documents
they render."""

BACKENDS = ("gp", "plant", "kinematic")
"""Backends of the tables, where present (``kinematic`` only beside the physics plant)."""


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    return "\n".join(out + ["| " + " | ".join(r) + " |" for r in rows])


def verdict(h: bool | None) -> str:
    return {True: "held", False: "**not held**", None: "—"}[h]


def judged(c: dict, seeds: str = "") -> str:
    """A claim row's verdict, or "undecided" where a redraw of its seeds flips it too often."""
    if c.get("decided", True):
        return verdict(c["held"])
    return f"undecided at {seeds or 'these seeds'} ({verdict(c['held'])} on these)"


def _alt_verdict(c: dict) -> str:
    k = c.get("kinematic")
    if k is None:
        return "—"
    return "same (GP models only)" if k["same"] else f"{judged(k, c['seeds'])}: {k['ours']}"


def claims_markdown(claims: list[dict]) -> str:
    alt = any(c.get("kinematic") for c in claims)
    flip = [c.get("flip_probability") for c in claims]
    rows = [
        [c["claim"], c["paper"], c["ours"], c["criterion"], judged(c, c["seeds"]), "—" if f is None else f"{f:.0%}"]
        + ([_alt_verdict(c)] if alt else [])
        + [c["seeds"]]
        for c, f in zip(claims, flip, strict=True)
    ]
    head = ["claim", "paper", "ours", "criterion", "verdict", "flips on a seed redraw"]
    return _table(head + (["on the kinematic plant"] if alt else []) + ["seeds"], rows)


def plant_change_text(claims: list[dict], plant: str) -> str:
    """What the change from the kinematic plant to ``plant`` does to the claims, from their verdicts."""
    reading = [c for c in claims if c.get("kinematic") and not c["kinematic"]["same"]]
    if not reading:
        return ""
    flipped = [c for c in reading if c["kinematic"]["held"] != c["held"]]
    head = (
        f"{len(reading)} of the {len(claims)} claims read a true-plant metric; the others read only the GP models, "
        f"which were fitted to {plant} data in both columns. "
    )
    if not flipped:
        return head + f"Every one of the {len(reading)} has the same verdict on the {plant} and the kinematic plant."
    return (
        f"{head}Verdicts that differ between the plants: "
        + "; ".join(
            f"{c['claim']} ({verdict(c['held'])} on {plant}, {verdict(c['kinematic']['held'])} on kinematic)"
            for c in flipped
        )
        + "."
    )


def timings_markdown(t: dict) -> str:
    rows = [[k, f"{v:.0f}"] for k, v in t.items() if k not in ("total", "total_minutes")]
    rows.append(["**total**", f"**{t['total']:.0f} ({t['total_minutes']:.1f} min)**"])
    return _table(["stage", "wall time (s)"], rows)


def over_bound(run: Run, start: str, b: str, median: float | None) -> list[str]:
    """The test scenario's bound (the earliest step the robot can be on the target at its top speed on
    that backend, or "infeasible") and the median settling step over it."""
    f = run.stage1.get("feasibility", {}).get(start, {}).get(b)
    if f is None:
        return ["n/a", "n/a"]
    if not f["feasible"]:
        return ["infeasible (" + ", ".join(f["why"]) + ")", "n/a"]
    bound = f["reach_bound_steps"]
    return [str(bound), "never" if median is None else f"{median / bound:.2f}"]


ENVIRONMENT.filters.update(verdict=verdict, judged=judged, bound=over_bound)


def machine_text(run: Run) -> str:
    """Where the run's stages ran, from the ``machine`` record of each stage's metrics: one machine's CPU,
    cores and instruction sets, with the kernels the pins chose, or "N machines" when the stages differ."""
    records = [m for n in STAGE_METRICS if (m := getattr(run, n).get("machine"))]
    where = {json.dumps({k: v for k, v in m.items() if k != "torch_kernels"}, sort_keys=True) for m in records}
    torch = {m["torch_kernels"] for m in records} - {None}
    if len(where) != 1 or len(torch) > 1:
        return f"{max(len(where), len(torch))} machines or settings" if records else "machine not recorded"
    m = records[0]
    isa = "AVX-512" if m["avx512"] else ("AVX2" if m["avx2"] else "no AVX2")
    kernels = f"torch's kernels {next(iter(torch))}, " if torch else ""
    blas = f", OpenBLAS's {m['openblas_kernels']} kernels" if m.get("openblas_kernels") else ""
    return f"{m['cpu']}, {m['cores']} cores, {isa}; {kernels}NumPy's loops {m['numpy_loops']}{blas}"


def results_context(run: Run, claims: list[dict], timings: dict) -> dict:
    """What ``results.md.j2`` shows: the run, the claims table, the plant sentence and the timings."""
    return {
        "run": run,
        "cfg": run.cfg,
        "selection": run.stage1.get("train_dynamics"),
        "claims_table": claims_markdown(claims),
        "plant_change": plant_change_text(claims, run.cfg.plant.backend),
        "timings_table": timings_markdown(timings),
        "machine": machine_text(run),
    }


def render_results(run: Run, claims: list[dict], timings: dict) -> str:
    """The README's results section (copied there between markers by ``make readme``)."""
    return render("results.md.j2", results_context(run, claims, timings))


def report_context(
    run: Run, claims: list[dict], timings: dict, previous: list[dict] | None = None, reps: list[Run] | None = None
) -> dict:
    """What ``report.md.j2`` shows: the results section's context, the run's tables' rows and the sentences
    worded by the numbers (None for a section the run has no metrics for)."""
    s1, s2, rob = run.stage1, run.stage2, run.evaluate["robustness"]
    feas = rob.get("feasibility", {})
    bad = [
        f"{label} from {start} ({', '.join(f['why'])})"
        for per in feas.values()
        for label, starts in per.items()
        for start, f in starts.items()
        if not f["feasible"]
    ]
    a = run.adapt
    return {
        **results_context(run, claims, timings),
        "starts": STARTS,
        "backends": BACKENDS,
        "previous": previous_context(claims, previous) if previous else None,
        # the families of the stage-1 table: the variants of a selection have a table of their own
        "stage1_families": [
            f
            for f in s1["families"]
            if f not in {f"{fam}_{v}" for k, fam in SELECTED.items() for v in s1.get(k, {}).get("variants", {})}
        ],
        "selected": SELECTED,
        "dynamics": {
            "validation_set": validation_set_context(s1) if "validation_set" in s1 else None,
            "turns": _turns(s1["randomisation"]["clockwise_fraction"]),
        }
        if s1.get("train_dynamics")
        else None,
        "most_contacts": max(s2["methods"], key=lambda m: s2[m]["plant"]["contacts"]),
        "infeasible": {
            k: infeasible_text(
                run.evaluate["generalisation"].get("infeasible", {"gp": {}, "plant": {}})[k],
                run.evaluate["generalisation"]["grid"]["n_starts"],
            )
            for k in ("gp", "plant")
        },
        "robustness": {
            "infeasible": "; ".join(bad) if bad else "none",
            "changes": changes_text(rob["conditions"]["changes"]),
            "hardest": change_text(rob["conditions"]["hardest"]),
        },
        "adapt": {
            "changes": changes_text(a["changes"]),
            "finetune_at": "; ".join(f"N in {ns} for `{k}`" for k, ns in a["finetune_at"].items()),
            # seconds of one refit per change (both candidates) and of one fine-tuning per seed, N = 100, M = 5000
            "refit_s": [g["budgets"]["100"]["refit_seconds"] for g in a["gp"].values() if "100" in g["budgets"]],
            "finetune_s": [
                d["seconds"]["5000"] for d in a["finetune_seconds"] if d["n"] == 100 and "5000" in d["seconds"]
            ],
        },
        "findings": findings(run, reps),
        "state_gp_finding": state_gp_finding(run),
        "not_held": [c for c in claims if c["held"] is False],
    }


def render_report(
    run: Run, claims: list[dict], timings: dict, previous: list[dict] | None = None, reps: list[Run] | None = None
) -> str:
    """``reports/REPORT.md``."""
    return render("report.md.j2", report_context(run, claims, timings, previous, reps))


def _turns(clockwise_fraction: float) -> str:
    """How the randomised variant's circles turn, in words."""
    if clockwise_fraction <= 0:
        return "counter-clockwise"
    if clockwise_fraction >= 1:
        return "clockwise"
    if clockwise_fraction == 0.5:
        return "left or right with equal probability"
    return f"clockwise with probability {clockwise_fraction:g}, else counter-clockwise,"


def validation_set_context(s1: dict) -> dict:
    """The validation set in numbers: how many scenarios of each kind, how many feasible, which not."""
    vs = s1["validation_set"]
    kinds = Counter(sc["kind"].replace("_", " ") for sc in vs["scenarios"])
    bad = [
        f"{sc['index']} ({sc['kind'].replace('_', ' ')}, {', '.join(sc['why'])})"
        for sc in vs["scenarios"]
        if not sc["feasible"]
    ]
    return {
        "n": vs["n_scenarios"],
        "n_feasible": vs["n_feasible"],
        "kinds": ", ".join(f"{n} {k}" for k, n in kinds.items()),
        "infeasible": "; ".join(bad) if bad else "none",
    }


def infeasible_text(per_path: dict[str, list[dict]], n_starts: int) -> str:
    """The infeasible grid starts per path, in words (count and list)."""
    parts = []
    for p, bad in per_path.items():
        if bad:
            starts = ", ".join("({:g}, {:g}, {:.2f})".format(*b["start"]) + f" [{', '.join(b['why'])}]" for b in bad)
            parts.append(f"{p}: {len(bad)} of {n_starts} ({starts})")
        else:
            parts.append(f"{p}: none of {n_starts}")
    return "; ".join(parts)


def change_text(change: dict) -> str:
    """A plant change (``PlantChange`` as JSON) in words: only what differs from the unchanged plant."""
    parts = []
    if change["motor_strength"] != [1.0, 1.0]:
        parts.append("motor strength × {:g} / {:g} (left / right)".format(*change["motor_strength"]))
    if change["tyre_radius"] != [1.0, 1.0]:
        parts.append("tyre radius × {:g} / {:g}".format(*change["tyre_radius"]))
    if change["payload_frac"]:
        parts.append(f"payload +{100 * change['payload_frac']:g} % of the robot's mass")
    if change["floor_friction"] != 1.0:
        parts.append(f"floor friction × {change['floor_friction']:g}")
    if change["speed_noise_frac"] is not None:
        parts.append(f"speed noise {100 * change['speed_noise_frac']:g} %")
    if change["mismatch"]:
        parts.append("swapped builds")
    if change.get("motors", "unchanged") != "unchanged":
        parts.append(f"the {MOTOR_LABELS.get(change['motors'], change['motors'])}")
    return ", ".join(parts) or "unchanged"


def changes_text(changes: dict) -> str:
    """Named plant changes in words: ```name` = what it changes; ...``."""
    return "; ".join(f"`{k}` = {change_text(v)}" for k, v in changes.items())


MOTOR_LABELS = {"webots": "Webots motors (the paper's robot)", "torque_limited": "torque-limited motors"}
ENVIRONMENT.filters["motors"] = lambda label: MOTOR_LABELS.get(label, label)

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
