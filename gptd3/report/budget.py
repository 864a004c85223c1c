"""Does TD3_1 need more training, and what else moves its score? The report's view of the sweeps ``make budget``
commits (issue 42), and their figure.

Three sweeps (``make budget``, docs/sweeps.md), each of the selected TD3_1 (or residual TD3_1) as stage 03
builds it, 10 seeds per setting:

* ``reports/sweeps/budget/``: TD3_1 at 40k, 160k and 640k learning steps;
* ``reports/sweeps/budget_residual/``: the residual TD3_1 at 40k and 160k (has it converged?);
* ``reports/sweeps/causes/``: TD3_1 at the paper's budget with each candidate of
  :data:`gptd3.evaluation.ablations.ABLATIONS` beside the paper configuration (the summary names and describes
  each, so the report needs nothing of the sweep's code).

Every setting trains its own runs: a shorter budget is not a checkpoint of a longer run (a run's exported
model is its best validated checkpoint, and the validation points depend on where the run ends).

A setting's score is stage 03's: the settled share on the feasible scenarios of the blind validation set, with
its interval over seeds and scenarios, and rliable's IQM of the speed score. A budget *moves* the score where
its interval lies wholly above the first budget's; a candidate *moves* it where its interval and the paper
row's do not overlap. ``python -m gptd3.report.budget`` draws :data:`FIGURE` from the committed summaries.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from gptd3.core.paths import find_repo

BUDGET = {"td3_1": "reports/sweeps/budget/summary.json", "td3_residual": "reports/sweeps/budget_residual/summary.json"}
"""The budget sweep of each family."""

CAUSES = "reports/sweeps/causes/summary.json"
"""The sweep of the candidates at the paper's budget."""

SWEEP_FILES = (*BUDGET.values(), CAUSES)
"""Every summary the report reads (the report stage's deps, where committed)."""

FIGURE = "reports/sweeps/budget/budget.png"
"""Settled share and speed IQM against learning steps, both families."""

TARGET = 0.95
"""The settled share issue 42 asks TD3_1 to reach on the feasible validation scenarios."""

STEPS_KEY = "stage1.total_steps"


def load_sweeps(root: Path | None = None) -> dict:
    """``{"budget": {family: summary or None}, "causes": summary or None}`` from the repository's committed
    summaries."""
    root = find_repo() if root is None else Path(root)

    def read(rel: str) -> dict | None:
        f = root / rel
        return json.loads(f.read_text()) if f.is_file() else None

    return {"budget": {fam: read(rel) for fam, rel in BUDGET.items()}, "causes": read(CAUSES)}


def _score(setting: dict) -> dict:
    v = setting["validation"]
    plant = setting.get("plant") or {}
    grids = [x["settled_fraction_mean"] for k, x in plant.items() if k.endswith("grid, feasible starts")]
    return {
        "seeds": len(setting["seeds"]),
        "settled": v["settled_fraction_mean"],
        "ci": v["settled_fraction_ci95_two_way"],
        "iqm": v["speed_iqm"],
        "iqm_ci": v["speed_iqm_ci95"],
        "gp": {s: m["settled_fraction"] for s, m in setting["starts"].items()},
        "plant": {s: plant[s]["settled_fraction_mean"] for s in setting["starts"] if s in plant} or None,
        "grid_gp": next(iter(setting.get("grids", {}).values()), {}).get("settled_fraction_mean"),
        "grid_plant": grids[0] if grids else None,
    }


def _family_rows(summary: dict) -> dict:
    rows = sorted(
        ({"steps": int(s["overrides"][STEPS_KEY]), **_score(s)} for s in summary["settings"]), key=lambda r: r["steps"]
    )
    first, last = rows[0], rows[-1]
    best = max(rows, key=lambda r: r["settled"])
    reached = next((r["steps"] for r in rows if r["settled"] >= TARGET), None)
    return {
        "family": summary["family"],
        "rows": rows,
        "first": first,
        "last": last,
        "best": best,
        "moved": best is not first and best["ci"][0] > first["ci"][1],
        "overlap_first_last": not (last["ci"][0] > first["ci"][1] or last["ci"][1] < first["ci"][0]),
        "reached": reached,
        "feasible": summary["settings"][0]["validation"]["feasible"],
        "scenarios": summary["settings"][0]["validation"]["episodes"],
        "profile": summary["profile"],
    }


def budget_view(sweeps: dict) -> dict | None:
    """The section's numbers: per family (:data:`BUDGET`) its rows by budget and what they show (module
    docstring), None for a family whose sweep is not committed; None where the TD3_1 one is not."""
    if sweeps["budget"].get("td3_1") is None:
        return None
    fams = {fam: None if s is None else _family_rows(s) for fam, s in sweeps["budget"].items()}
    return {"families": fams, "target": TARGET, "figure": Path(FIGURE).relative_to("reports").as_posix()}


def causes_view(sweeps: dict) -> dict | None:
    """The candidates' rows beside the paper row, the one that moves the settled share most and whether its
    interval leaves the paper row's; None where the sweep is not committed."""
    s = sweeps["causes"]
    if s is None:
        return None
    rows = [{"ablation": x["ablation"], "description": x["ablation_description"], **_score(x)} for x in s["settings"]]
    paper = next(r for r in rows if r["ablation"] == "paper")
    for r in rows:
        r["delta_points"] = 100 * (r["settled"] - paper["settled"])
        r["apart"] = r["ci"][0] > paper["ci"][1] or r["ci"][1] < paper["ci"][0]
    others = [r for r in rows if r is not paper]
    best = max(others, key=lambda r: r["settled"]) if others else None
    return {
        "rows": rows,
        "paper": paper,
        "best": best,
        "raises": best is not None and best["settled"] > paper["settled"],
        "reached": [r["ablation"] for r in rows if r["settled"] >= TARGET],
        "target": TARGET,
        "steps": int(s["settings"][0]["overrides"].get(STEPS_KEY, 0)) or None,
    }


def draw(sweeps: dict, path: Path) -> Path:
    """:data:`FIGURE`: the validation settled share (left) and speed IQM (right) of each family against learning
    steps, with their 95 % intervals, and the 95 % target."""
    import matplotlib  # lazy: drawing is a command of its own, the report stage only words the numbers

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # lazy: as above

    from gptd3.viz.palette import color_of  # lazy: as above

    view = budget_view(sweeps)
    if view is None:
        raise FileNotFoundError(f"{BUDGET['td3_1']}: the TD3_1 budget sweep is not committed (make budget)")
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6), constrained_layout=True)
    for fam, f in view["families"].items():
        if f is None:
            continue
        x = [r["steps"] for r in f["rows"]]
        colour = color_of(fam)
        for ax, key, ci in ((axes[0], "settled", "ci"), (axes[1], "iqm", "iqm_ci")):
            y = [r[key] for r in f["rows"]]
            err = [[r[key] - r[ci][0] for r in f["rows"]], [r[ci][1] - r[key] for r in f["rows"]]]
            ax.errorbar(
                x, y, yerr=err, marker="o", capsize=3, label=f"{fam} ({f['rows'][0]['seeds']} seeds)", color=colour
            )
    axes[0].axhline(TARGET, color="grey", ls="--", lw=1, label=f"{TARGET:.0%}")
    axes[0].set_ylabel("settled share, feasible validation scenarios")
    axes[1].set_ylabel("speed score IQM")
    ticks = sorted({r["steps"] for f in view["families"].values() if f for r in f["rows"]})
    for ax in axes:
        ax.set_xscale("log")
        ax.set_xticks(ticks, [f"{t / 1000:g}k" if t >= 1000 else str(t) for t in ticks])
        ax.minorticks_off()
        ax.set_xlabel("learning steps")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main() -> int:
    """Draw :data:`FIGURE` from the committed budget sweeps."""
    root = find_repo()
    try:
        out = draw(load_sweeps(root), root / FIGURE)
    except FileNotFoundError as exc:
        print(f"budget: {exc}", file=sys.stderr)
        return 2
    print(out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
