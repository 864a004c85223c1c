"""``reports/REPORT.md`` and the README's results section, rendered from one run's metrics only.

Every number is formatted from ``reports/metrics/*.json`` (and the resolved configuration of the same run);
every sentence that states a finding is built from those numbers, with its wording chosen by them. The
documents are Jinja2 templates in ``reports/templates/`` (headings, fixed sentences, layout); this module
computes what they show: the tables, the sentences worded by the numbers (with :mod:`gptd3.findings`) and
the claim rows. A template that reads a name the context lacks fails to render. The report stage
(``08_report``) writes both documents, so a wording change re-renders in seconds; a test re-renders the
committed report from the committed metrics and compares it character for character.

``python -m gptd3.report`` copies the generated results section into README.md (``make readme``).
"""

from __future__ import annotations

import re
import sys
from collections import Counter
from pathlib import Path

import jinja2

from gptd3.claims import Run, fmt, pct
from gptd3.findings import SELECTED, findings, start_label

TEMPLATES = Path(__file__).resolve().parents[1] / "reports" / "templates"
"""The documents' templates, beside what they render, in the checkout this module comes from (not the working
directory's): ``report.md.j2`` (REPORT.md) includes ``results.md.j2`` (the README's results). They are deps of
the report stage in dvc.yaml (a test checks it)."""

STARTS = ("origin", "untrained")
BACKENDS = ("gp", "plant", "kinematic")
"""Backends of the tables, where present (``kinematic`` only beside the physics plant)."""


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


def verdict(h: bool | None) -> str:
    return {True: "held", False: "**not held**", None: "—"}[h]


def judged(c: dict, seeds: str = "") -> str:
    """A claim row's verdict, or "undecided" where a redraw of its seeds flips it too often."""
    if c.get("decided", True):
        return verdict(c["held"])
    return f"undecided at {seeds or 'these seeds'} ({verdict(c['held'])} on these)"


def flip_text(c: dict) -> str:
    """The share of seed redraws that flip a verdict, as the claims table prints it."""
    f = c.get("flip_probability")
    return "—" if f is None else f"{f:.0%}"


def _alt_verdict(c: dict) -> str:
    k = c.get("kinematic")
    if k is None:
        return "—"
    if k["same"]:
        return "same (GP models only)"
    return f"{judged(k, c['seeds'])}: {k['ours']}"


def claims_markdown(claims: list[dict]) -> str:
    alt = any(c.get("kinematic") for c in claims)
    rows = [
        [c["claim"], c["paper"], c["ours"], c["criterion"], judged(c, c["seeds"]), flip_text(c)]
        + ([_alt_verdict(c)] if alt else [])
        + [c["seeds"]]
        for c in claims
    ]
    head = ["claim", "paper", "ours", "criterion", "verdict", "flips on a seed redraw"]
    head += (["on the kinematic plant"] if alt else []) + ["seeds"]
    return _table(head, rows)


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
        head
        + "Verdicts that differ between the plants: "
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


# --------------------------------------------------------------------------------------------------
# Rendering
# --------------------------------------------------------------------------------------------------


def _environment() -> jinja2.Environment:
    """The templates' environment: a missing name raises, a block tag alone on its line leaves no line behind,
    nothing is escaped (the output is Markdown). ``x|num(spec)`` formats a number as ``f"{x:spec}"`` does."""
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(TEMPLATES),
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=True,
        lstrip_blocks=True,
        autoescape=False,
    )
    env.filters["num"] = format
    return env


ENVIRONMENT = _environment()


def render(template: str, context: dict) -> str:
    """``template`` (a file name in :data:`TEMPLATES`) rendered with ``context``."""
    return ENVIRONMENT.get_template(template).render(context)


def results_context(run: Run, claims: list[dict], timings: dict) -> dict:
    """What ``results.md.j2`` shows: the run, the claims table, the plant sentence and the timings."""
    return {
        "run": run,
        "cfg": run.cfg,
        "selection": run.stage1.get("train_dynamics"),
        "claims_table": claims_markdown(claims),
        "plant_change": plant_change_text(claims, run.cfg.plant.backend),
        "timings_table": timings_markdown(timings),
    }


def render_results(run: Run, claims: list[dict], timings: dict) -> str:
    """The README's results section (copied there between markers by ``make readme``)."""
    return render("results.md.j2", results_context(run, claims, timings))


def report_context(
    run: Run, claims: list[dict], timings: dict, previous: list[dict] | None = None, reps: list[Run] | None = None
) -> dict:
    """What ``report.md.j2`` shows: the results section's context and every section's tables and sentences
    (None for a section the run has no metrics for)."""
    return {
        **results_context(run, claims, timings),
        "motors": motors_context(run) if run.data.get("motor_response") else None,
        "previous_claims": previous_claims_table(claims, previous, PREVIOUS) if previous else None,
        "gp_table": gp_table(run),
        "stage1": stage1_context(run),
        "dynamics": dynamics_context(run),
        "stage2": stage2_context(run),
        "generalisation": generalisation_context(run),
        "reachability": reachability_context(run),
        "validation": validation_context(run),
        "robustness": robustness_context(run),
        "adapt": adapt_context(run),
        "findings": findings(run, reps),
        "not_held": [c for c in claims if c["held"] is False],
    }


def render_report(
    run: Run, claims: list[dict], timings: dict, previous: list[dict] | None = None, reps: list[Run] | None = None
) -> str:
    """``reports/REPORT.md``."""
    return render("report.md.j2", report_context(run, claims, timings, previous, reps))


# --------------------------------------------------------------------------------------------------
# Sections: what each one shows beside its fixed text
# --------------------------------------------------------------------------------------------------


def gp_table(run: Run) -> str:
    """The GP models' accuracy per robot against the noise and, on the physics plant, the transient."""
    g = run.gp
    rows = [
        [name]
        + [f"{r[f'mse_{o}']:.2e}", f"{r[f'mse_{o}'] / r[f'noise_var_{o}']:.1f}"]
        + ([f"{r[f'history_ms_{o}'] / r[f'noise_var_{o}']:.1f}"] if f"history_ms_{o}" in r else [])
        for name, r in g["per_robot"].items()
        for o in ("v", "omega")
    ]
    rows = [[r[0], o, *r[1:]] for r, o in zip(rows, ["v", "ω"] * len(g["per_robot"]), strict=True)]
    head = ["robot", "output", "MSE", "MSE / noise variance"]
    if "history_ms_v" in g:
        head.append("transient mean square / noise variance")
    return _table(head, rows)


def _settling_row(name: str, start: str, b: str, d: dict) -> list[str]:
    return [name, start, b, fmt(d["settling_step_median"]), pct(d["settled_fraction"]), f"{d['iae_median']:.3f}"]


def _over_bound(run: Run, start: str, b: str, median: float | None) -> list[str]:
    """The test scenario's bound (the earliest step the robot can be on the target at its top speed on
    that backend, or "infeasible") and the median settling step over it."""
    f = run.stage1.get("feasibility", {}).get(start, {}).get(b)
    if f is None:
        return ["n/a", "n/a"]
    if not f["feasible"]:
        return ["infeasible (" + ", ".join(f["why"]) + ")", "n/a"]
    bound = f["reach_bound_steps"]
    return [str(bound), "never" if median is None else f"{median / bound:.2f}"]


def stage1_context(run: Run) -> dict:
    """Every stage-1 controller's tracking, and the TD3_1 variants of the reward and GP-value ablations;
    each row with its scenario's bound and the median settling step over it."""
    variants = {f"{fam}_{v}" for key, fam in SELECTED.items() for v in run.stage1.get(key, {}).get("variants", {})}
    rows = []
    for fam in (f for f in run.stage1["families"] if f not in variants):  # the variants have a table of their own
        for start in STARTS:
            for b in (b for b in BACKENDS if b in run.stage1[fam][start]):
                d = run.stage1[fam][start][b]
                rows.append(
                    _settling_row(fam, start, b, d)
                    + _over_bound(run, start, b, d["settling_step_median"])
                    + [fmt(d["rmse_median"], 4), f"{d['reward_median']:.1f}"]
                )
    abl = []
    for fam, per in run.evaluate["stage1_ablations"].items():
        for start in STARTS:
            for b in (b for b in BACKENDS if b in per[start]):
                d = per[start][b]
                abl.append(
                    _settling_row(fam, start, b, d)
                    + _over_bound(run, start, b, d["settling_step_median"])
                    + [f"{d['final_error_median']:.3f}"]
                )
    head = ["start", "backend", "settling step (median)", "settled", "IAE (m·s)", "bound (step)", "median / bound"]
    return {
        "table": _table(["controller", *head, "RMSE after settling (m)", "reward"], rows),
        "ablations": _table(["TD3_1 variant", *head, "final error (m)"], abl),
    }


DYNAMICS_FAMILIES = (
    "td3_1_mean",
    "td3_1_posterior",
    "td3_1_randomised",
    "td3_1",
    "td3_residual_mean",
    "td3_residual_posterior",
    "td3_residual_randomised",
    "td3_residual",
    "kanayama",
)
"""Rows of the training-dynamics ablation table: each selected family's variants and default, and the law."""


def _turns(clockwise_fraction: float) -> str:
    """How the randomised variant's circles turn, in words."""
    if clockwise_fraction <= 0:
        return "counter-clockwise"
    if clockwise_fraction >= 1:
        return "clockwise"
    if clockwise_fraction == 0.5:
        return "left or right with equal probability"
    return f"clockwise with probability {clockwise_fraction:g}, else counter-clockwise,"


def _interval(ci: list[float]) -> str:
    return f"{pct(ci[0])} … {pct(ci[1])}"


def selection_rows(s1: dict) -> list[list[str]]:
    """One row per (family, variant) of the choice: rank, score with its interval, median, per seed."""
    rows = []
    for key, fam in SELECTED.items():
        sel = s1.get(key)
        if not sel:
            continue
        for v in sel["ranking"]:
            d = sel["variants"][v]
            rows.append(
                [
                    fam,
                    f"{v} (chosen)" if v == sel["chosen"] else v,
                    str(sel["ranking"].index(v) + 1),
                    pct(d["settled_fraction"]),
                    _interval(d["ci95"]),
                    fmt(d["settling_step_median"]),
                    ", ".join(pct(x) for x in d["per_run"].values()),
                ]
            )
    return rows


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


def dynamics_context(run: Run) -> dict | None:
    """The training-dynamics ablation: validation scores of every variant of both selected families and
    every variant on every backend (None where the run has no selection)."""
    s1 = run.stage1
    sel = s1.get("train_dynamics")
    if not sel:
        return None
    rows = []
    for fam in (f for f in DYNAMICS_FAMILIES if f in s1["families"]):
        for b in (b for b in BACKENDS if b in s1[fam]["origin"]):
            cells = []
            for start in STARTS:
                d = s1[fam][start][b]
                ratio = _over_bound(run, start, b, d["settling_step_median"])[1]
                cells += [pct(d["settled_fraction"]), fmt(d["settling_step_median"]), ratio]
            rows.append([fam, str(len(set(s1[fam]["origin"][b]["runs"]))), b, *cells])
    head = ["controller", "seeds", "backend"]
    head += [f"{start_label(run, s)}: {what}" for s in STARTS for what in ("settled", "median", "median / bound")]
    vhead = ["family", "variant", "rank", "validation: settled", "95% interval", "median settling step"]
    return {
        "validation_table": _table([*vhead, "settled per seed"], selection_rows(s1)),
        "validation_set": validation_set_context(s1) if "validation_set" in s1 else None,
        "residual": s1.get("residual_dynamics"),
        "table": _table(head, rows),
        "turns": _turns(s1["randomisation"]["clockwise_fraction"]),
    }


def stage2_context(run: Run) -> dict:
    """The formation table, the collisions (true plants only: the GP models have no bodies) and the
    residual-policy comparison."""
    s2 = run.stage2
    rows = [
        [
            m,
            b,
            str(d["n_runs"]),
            f"{d['total_reward_median']:.2f}",
            f"{d['mean_e_d']:.4f}",
            f"{d['mean_e_c']:.4f}",
            f"{d['mean_e_c_k960']:.4f}",
            f"{d['final_e_d']:.4f}",
        ]
        for m in s2["methods"]
        for b in BACKENDS
        if b in s2[m]
        for d in [s2[m][b]]
    ]
    head = ["method", "backend", "runs", "total reward", "mean e_d (m)", "mean e_c (m)"]
    head += ["mean e_c, k ≤ 960 (m)", "final e_d (m)"]
    contacts = [
        [m, b, f"{d['contacts']:.1f}", f"{d['contact_s']:.2f}", f"{d['closest_m']:.4f}"]
        for m in s2["methods"]
        for b in BACKENDS
        if b in s2[m] and b != "gp"
        for d in [s2[m][b]]
    ]
    worst = max(s2["methods"], key=lambda m: s2[m]["plant"]["contacts"])
    res = [
        [
            label.replace("_", " "),
            b,
            f"{imp['e_c_reduction_pct_median']:+.2f} %",
            f"{imp['e_c_reduction_pct_ci95'][0]:+.2f} … {imp['e_c_reduction_pct_ci95'][1]:+.2f}",
            f"{imp['total_reward_delta_median']:+.3f}",
            f"{imp['total_reward_delta_ci95'][0]:+.3f} … {imp['total_reward_delta_ci95'][1]:+.3f}",
            str(len(imp["seeds"])),
        ]
        for label, per in run.evaluate["residual"].items()
        for b, imp in per.items()
    ]
    return {
        "table": _table(head, rows),
        "contacts_table": _table(
            ["method", "backend", "contacts per episode", "time in contact (s)", "closest centres (m)"], contacts
        ),
        "most_contacts": {"method": worst, **s2[worst]["plant"]},
        "residual_table": _table(
            ["TD3_2 input", "backend", "e_c reduction vs TD3_1", "95% CI", "total reward gain", "95% CI", "seeds"], res
        ),
    }


def _grid_table(paths: dict) -> str:
    """Settling per leader path and controller over the feasible starts of a grid."""
    rows = [
        [p, fam, pct(d["settled_fraction"]), fmt(d["settling_step_median"]), str(d["n_runs"])]
        for p, per in paths.items()
        for fam, d in per.items()
    ]
    return _table(["path", "controller", "settled", "median settling step", "runs"], rows)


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


def generalisation_context(run: Run) -> dict:
    """The start grid on the GP models and, for ``evaluate.grid.plant_paths``, on the true plant (None
    where there are none), each over its feasible starts, with the infeasible ones listed."""
    gen = run.evaluate["generalisation"]
    plant = gen.get("plant")
    n = gen["grid"]["n_starts"]
    infeasible = gen.get("infeasible", {"gp": {}, "plant": {}})
    return {
        "table": _grid_table(gen["paths"]),
        "infeasible": infeasible_text(infeasible["gp"], n),
        "plant": {**plant, "table": _grid_table(plant["paths"]), "infeasible": infeasible_text(infeasible["plant"], n)}
        if plant and plant["paths"]
        else None,
    }


def reachability_context(run: Run) -> dict | None:
    """Whether the evaluated robot can keep up with each path, on its GP model and as the true robot."""
    r = run.evaluate.get("reachability")
    if not r:
        return None
    rows = [
        [
            p,
            f"{d['peak_speed_m_s']:.3f}",
            f"{d['gp']['outrun_s']:.1f} s, {100 * d['gp']['lag_bound_m']:.1f} cm",
            f"{d['true_steady_state']['outrun_s']:.1f} s, {100 * d['true_steady_state']['lag_bound_m']:.1f} cm",
        ]
        for p, d in r["paths"].items()
    ]
    head = ["path", "peak target speed (m/s)", "outrun on the GP: time, B", "outrun as the true robot: time, B"]
    return {"table": _table(head, rows)}


def validation_context(run: Run) -> dict | None:
    """Every compared controller on the validation scenarios that chose TD3_1's training dynamics."""
    val = run.evaluate.get("validation")
    if not val:
        return None
    rows = [
        [fam, pct(d["settled_fraction"]), _interval(d["ci95"]), fmt(d["settling_step_median"]), str(d["n_runs"])]
        for fam, d in val["families"].items()
    ]
    head = ["controller", "settled (feasible scenarios)", "95% interval", "median settling step", "policies"]
    return {"table": _table(head, rows)}


def robustness_context(run: Run) -> dict:
    """The robustness sweeps on the true plant: their changes in words and both stages' tables."""
    rob = run.evaluate["robustness"]
    feas = rob.get("feasibility", {})

    def settled(sweep: str, label: str, start: str, d: dict) -> str:
        f = feas.get(sweep, {}).get(label, {}).get(start)
        return pct(d["settled_fraction"]) if f is None or f["feasible"] else "infeasible"

    rows1 = [
        [
            sweep,
            label,
            fam,
            settled(sweep, label, "origin", st["origin"]),
            settled(sweep, label, "untrained", st["untrained"]),
            f"{st['origin']['iae_median']:.3f}",
            f"{st['origin']['final_error_median']:.3f}",
        ]
        for sweep, per in rob["stage1"].items()
        for label, fams in per.items()
        for fam, st in fams.items()
    ]
    head1 = ["sweep", "level", "controller", "settled (origin)", "settled (untrained)"]
    head1 += ["IAE origin (m·s)", "final error origin (m)"]
    first = next(iter(next(iter(rob["stage2"].values())).values()))
    meths = [m for m in first if m != "improvement"]
    rows2 = []
    for sweep, per in rob["stage2"].items():
        for label, d in per.items():
            imp = d.get("improvement")
            rows2.append(
                [sweep, label]
                + [f"{d[m]['mean_e_c']:.4f}" for m in meths]
                + [f"{imp['e_c_reduction_pct_median']:+.2f} %" if imp else "n/a"]
            )
    bad = [
        f"{label} from {start} ({', '.join(f['why'])})"
        for per in feas.values()
        for label, starts in per.items()
        for start, f in starts.items()
        if not f["feasible"]
    ]
    return {
        "infeasible": "; ".join(bad) if bad else "none",
        "changes": changes_text(rob["conditions"]["changes"]),
        "hardest": change_text(rob["conditions"]["hardest"]),
        "stage1_table": _table(head1, rows1),
        "stage2_table": _table(["sweep", "level", *meths, "GPTD3 e_c reduction"], rows2),
    }


def adapt_context(run: Run) -> dict:
    """When a robot changes: the GP's held-out error and the controllers' settling against the new data,
    and what one adaptation at N = 100, M = 5000 costs."""
    a = run.adapt
    conditions = (*STARTS, *run.cfg.adapt.paths)
    rows = []
    for label, per_f in a["controllers"].items():
        gp = a["gp"][label]
        for fam, per_n in per_f.items():
            for n, conds in per_n.items():
                refit = gp["budgets"].get(n)
                err = gp["old"] if refit is None else refit["errors"][refit["chosen"]]
                rows.append(
                    [label, fam, n, "old" if refit is None else refit["chosen"], f"{err['score']:.3f}"]
                    + [pct(conds[s]["settled_fraction"]) for s in conditions]
                    + [fmt(conds[s]["settling_step_median"]) for s in STARTS]
                )
    head = ["change", "controller", "N", "GP", "GP held-out error"]
    head += [f"settled ({s})" for s in conditions] + [f"median step ({s})" for s in STARTS]
    return {
        "changes": changes_text(a["changes"]),
        "finetune_at": "; ".join(f"N in {ns} for `{k}`" for k, ns in a["finetune_at"].items()),
        "table": _table(head, rows),
        # seconds of one refit per change (both candidates) and of one fine-tuning per seed, N = 100, M = 5000
        "refit_s": [g["budgets"]["100"]["refit_seconds"] for g in a["gp"].values() if "100" in g["budgets"]],
        "finetune_s": [d["seconds"]["5000"] for d in a["finetune_seconds"] if d["n"] == 100 and "5000" in d["seconds"]],
    }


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

PREVIOUS = "previous run on the torque-limited plant"
"""What the report calls the run whose claims ``reports/previous/torque_limited/`` keeps."""


def motors_context(run: Run) -> dict:
    """Per robot and motor model: how well a one-hold sample measures the steady response, and why; a
    generated sentence on whether it does."""
    g = 9.81 * run.cfg.plant.physics.tyre_friction[0]
    rows = [
        [
            MOTOR_LABELS.get(label, label) + (" (this run)" if label == run.cfg.plant.motors else ""),
            name,
            f"{m['hold_bias_v']:.3g}",
            f"{m['hold_bias_omega']:.3g}",
            f"{m['rise_s']:.3f}",
            f"{m['reversal_s']:.3f}",
            f"{m['peak_accel_m_s2']:.1f}",
            f"{m['min_tyre_load_frac']:.2f} / {m['unloaded_s'] * 1000:.0f}",
            f"{m['steady_vs_kinematic_v']:.2%} / {m['steady_vs_kinematic_omega']:.2%}",
        ]
        for label, per_robot in run.data["motor_response"].items()
        for name, m in per_robot.items()
    ]
    head = [
        "motors",
        "robot",
        "hold-sample bias v / noise var",
        "bias ω / noise var",
        "90 % rise 0 → 40 rad/s (s)",
        "reversal ±40 (s)",
        f"peak acceleration (m/s², μg = {g:.1f})",
        "min tyre load (share of weight) / time unloaded (ms)",
        "steady vs kinematic map (rms, v / ω)",
    ]
    return {"table": _table(head, rows), "text": motors_text(run)}


def motors_text(run: Run) -> str:
    """A generated sentence on the motors: does a one-hold sample measure the steady response?"""
    m = run.data["motor_response"]
    worst = {label: max(max(r["hold_bias_v"], r["hold_bias_omega"]) for r in per.values()) for label, per in m.items()}
    parts = [
        f"with the {MOTOR_LABELS.get(label, label)} the largest hold-sample bias over the robots is "
        f"{w:.3g} x the sensor-noise variance ({'below' if w < 1 else 'above'} the noise)"
        for label, w in worst.items()
    ]
    text = "; ".join(parts) + "."
    return text[0].upper() + text[1:]


def previous_claims_table(claims: list[dict], previous: list[dict], before: str) -> str:
    """Every claim's number and verdict in a previous run beside this run's, and a sentence on what changed."""
    old = {c["id"]: c for c in previous}
    rows = [
        [c["claim"]]
        + ([old[c["id"]]["ours"], verdict(old[c["id"]]["held"])] if c["id"] in old else ["(not judged)", ""])
        + [c["ours"], judged(c, c["seeds"])]
        for c in claims
    ]
    table = _table(["claim", f"ours, {before}", "verdict", "ours, this run", "verdict"], rows)
    changed = [c for c in claims if c["id"] in old and old[c["id"]]["held"] != c["held"]]
    if not changed:
        return table + f"\n\nNo claim changes verdict between the {before} and this run."
    return table + (
        f"\n\n{len(changed)} of {len(claims)} claims change verdict between the {before} and this run: "
        + "; ".join(f"{c['claim']} ({verdict(old[c['id']]['held'])} → {judged(c, c['seeds'])})" for c in changed)
        + "."
    )


def stage_timings(run: Run) -> dict:
    """Wall time of each stage as recorded in its metrics file (the stage's work, without kernel start)."""
    t = {
        name: float(m["wall_seconds"])
        for name, m in (
            ("synthesize", run.data),
            ("fit_gp", run.gp),
            ("train_stage1", run.stage1),
            ("train_stage2", run.stage2),
            ("evaluate", run.evaluate),
            ("adapt", run.adapt),
        )
    }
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
