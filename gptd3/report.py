"""``reports/REPORT.md`` and the README's results section, rendered from one run's metrics only.

Every number is formatted from ``reports/metrics/*.json`` (and the resolved configuration of the same run);
every sentence that states a finding is built from those numbers, with its wording chosen by them. The
report stage (``07_report``) writes it, so a wording change re-renders in seconds; a test re-renders the
committed report from the committed metrics and compares it character for character.

``python -m gptd3.report`` copies the generated results section into README.md (``make readme``).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

from gptd3.claims import Run, fmt, pct
from gptd3.findings import findings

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


def plants_text(run: Run) -> str:
    """Which true plant the verdicts are on, and what the second column is."""
    if run.cfg.plant.backend != "mujoco":
        return f"True plant: **{run.cfg.plant.backend}**.\n\n"
    return (
        "True plant: **mujoco** (a physics simulation of the Khepera team). The column *on the kinematic plant* "
        "judges the same trained policies on the same robots' steady-state wheel map (no inertia, slip or "
        "contact); the GP models are the ones fitted to the physics data.\n\n"
    )


def td3_1_text(run: Run) -> str:
    """Which TD3_1 the claims judge: the dynamics it trained in and how that was chosen."""
    sel = run.stage1.get("train_dynamics")
    if not sel:
        return ""
    how = "chosen on validation scenarios" if sel["mode"] == "select" else "set in params.yaml"
    paper = "" if sel["chosen"] == "mean" else "; the paper's TD3_1, trained in the GP means, is `td3_1_mean`"
    return (
        f"TD3_1 below is the default TD3_1: trained in the GP **{sel['chosen']}** dynamics ({how}, see the "
        f"report's training-dynamics ablation{paper}).\n\n"
    )


def render_results(run: Run, claims: list[dict], timings: dict) -> str:
    """The README's results section (copied there between markers by ``make readme``)."""
    s = run.evaluate["seeds"]
    sc = run.cfg.scenario
    return (
        f"Profile **{run.evaluate['profile']}**; seeds: stage 1 {s['stage1']}, stage 2 {s['stage2']}, "
        f"DDPG/TD3 {s['baselines']}. Intervals are bootstrap 95 % CIs over seeds. A run has settled when its "
        f"position error stays below {sc.settle_tol_m:g} m from the settling step to the end of the episode, for at "
        f"least {sc.settle_dwell_s:g} s.\n\n"
        + plants_text(run)
        + td3_1_text(run)
        + claims_markdown(claims)
        + "\n\n"
        + plant_change_text(claims, run.cfg.plant.backend)
        + "\n\nWall time per stage (2 cores):\n\n"
        + timings_markdown(timings)
        + "\n"
    )


# --------------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------------


def gp_section(run: Run) -> str:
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
    return "\n".join(
        [
            f"## GP models (data from the {run.cfg.plant.backend} plant)",
            "",
            "![Fig. 6 analogue](figures/gp_fig6.png)",
            "",
            "![transient](figures/gp_transient.png)",
            "",
            "![calibration](figures/gp_calibration.png)",
            "",
            _table(head, rows),
            "",
        ]
    )


def settling_section(run: Run) -> str:
    """What the dwell changed: each stage-1 reading with and without it."""
    sc = run.cfg.scenario
    rows = []
    for fam in run.stage1["families"]:
        for start in STARTS:
            for b in (b for b in BACKENDS if b in run.stage1[fam][start]):
                d = run.stage1[fam][start][b]
                old = d["no_dwell"]
                rows.append(
                    [
                        fam,
                        start,
                        b,
                        f"{pct(old['settled_fraction'])}, median {fmt(old['settling_step_median'])}",
                        f"{pct(d['settled_fraction'])}, median {fmt(d['settling_step_median'])}",
                    ]
                )
    changed = sum(r[3] != r[4] for r in rows)
    return "\n".join(
        [
            "## The settling definition",
            "",
            f"A run has settled at step k if its position error stays below {sc.settle_tol_m:g} m from k to the end of "
            f"the episode **and that stretch lasts at least {sc.settle_dwell_s:g} s** ({sc.settle_dwell_steps} physics "
            "steps); otherwise it has not settled. Earlier versions of this report counted any run inside the "
            "tolerance at the last step, so a first entry a few steps before the end counted as settled. Every "
            f"number in this report uses the dwell; the old reading is shown once here ({changed} of {len(rows)} "
            "readings change):",
            "",
            _table(
                [
                    "controller",
                    "start",
                    "backend",
                    "without the dwell (old)",
                    f"with the {sc.settle_dwell_s:g} s dwell",
                ],
                rows,
            ),
            "",
        ]
    )


def _settling_row(name: str, start: str, b: str, d: dict) -> list[str]:
    return [name, start, b, fmt(d["settling_step_median"]), pct(d["settled_fraction"]), f"{d['iae_median']:.3f}"]


def stage1_section(run: Run) -> str:
    rows = []
    for fam in run.stage1["families"]:
        for start in STARTS:
            for b in (b for b in BACKENDS if b in run.stage1[fam][start]):
                d = run.stage1[fam][start][b]
                rows.append(_settling_row(fam, start, b, d) + [fmt(d["rmse_median"], 4), f"{d['reward_median']:.1f}"])
    abl = []
    for fam, per in run.evaluate["stage1_ablations"].items():
        for start in STARTS:
            for b in (b for b in BACKENDS if b in per[start]):
                d = per[start][b]
                abl.append(_settling_row(fam, start, b, d) + [f"{d['final_error_median']:.3f}"])
    head = ["start", "backend", "settling step (median)", "settled", "IAE (m·s)"]
    return "\n".join(
        [
            "## Stage 1: single-robot tracking",
            "",
            "![Fig. 7 analogue, GP environment](figures/stage1_fig7.png)",
            "",
            "![Fig. 7 analogue, true plant](figures/stage1_fig7_plant.png)",
            "",
            "![TD3_1 learning curves](figures/stage1_learning_curves.png)",
            "",
            _table(["controller", *head, "RMSE after settling (m)", "reward"], rows),
            "",
            "### Reward readings and the value of the GP model",
            "",
            "TD3_1 variants on both backends (median over seeds; settled fraction over seeds × noise runs):",
            "",
            _table(["TD3_1 variant", *head, "final error (m)"], abl),
            "",
            "`td3_1`: trained in the GP models with our default reward; `td3_1_literal`: the literal reading of "
            "eqs. 14–20; `td3_1_nominal`: trained in the nominal kinematic model (ideal actuators, no GP).",
            "",
            "![value of the GP model](figures/evaluate_gp_value.png)",
            "",
        ]
    )


DYNAMICS_FAMILIES = ("td3_1_mean", "td3_1_posterior", "td3_1_randomised", "td3_residual", "td3_1", "kanayama")
"""Rows of the training-dynamics ablation table: the variants, the residual, the default and the law."""


def _range(pair) -> str:
    return f"{pair[0]:g} to {pair[1]:g}"


def training_dynamics_section(run: Run) -> str:
    """The training-dynamics ablation: validation scores, the choice, the variants on every backend, and
    the randomisation ranges (part of the result)."""
    s1 = run.stage1
    sel = s1.get("train_dynamics")
    if not sel:
        return ""
    val = [
        [
            v,
            pct(d["settled_fraction"]),
            fmt(d["settling_step_median"]),
            ", ".join(f"{pct(x)}" for x in d["per_seed"].values()),
        ]
        for v, d in sel["variants"].items()
    ]
    rows = []
    for fam in (f for f in DYNAMICS_FAMILIES if f in s1["families"]):
        for b in (b for b in BACKENDS if b in s1[fam]["origin"]):
            cells = []
            for start in STARTS:
                d = s1[fam][start][b]
                cells += [pct(d["settled_fraction"]), fmt(d["settling_step_median"])]
            rows.append([fam, str(len(set(s1[fam]["origin"][b]["runs"]))), b, *cells])
    rz = s1["randomisation"]
    how = (
        f"chosen on validation: **{sel['chosen']}**"
        if sel["mode"] == "select"
        else f"set in params.yaml: **{sel['chosen']}** (best on validation: {sel['best_on_validation']})"
    )
    return "\n".join(
        [
            "### What TD3_1 trains in: the training-dynamics ablation",
            "",
            "Three variants of TD3_1 differ only in what they train in: the GP posterior **mean** (the paper), "
            "one function drawn from each robot's GP **posterior** per episode (pathwise sampling with random "
            "Fourier features, so the policy meets the model's own uncertainty), and **randomised**: posterior "
            "functions plus randomised actuators and paths. The residual TD3_1 (`td3_residual`) adds a learned "
            f"correction of at most {s1['residual_bound']:g} of the action range to Kanayama's action, trained in "
            f"the chosen dynamics. Each trains on seeds {s1['variant_seeds']}.",
            "",
            "The randomised variant draws per training episode (uniformly): a gain per wheel of "
            f"{_range(rz['wheel_gain'])}, a command delay of {_range(rz['delay_steps'])} physics steps, and a "
            f"leader path: a line with probability {rz['line_fraction']:g} (start x {_range(rz['line_start_m'][0])} m, "
            f"y {_range(rz['line_start_m'][1])} m, any heading, {_range(rz['line_speed_m_s'])} m/s), else a "
            f"{_turns(rz['clockwise_fraction'])} circle (centre x {_range(rz['circle_center_m'][0])} m, "
            f"y {_range(rz['circle_center_m'][1])} m, radius {_range(rz['circle_radius_m'])} m, speed "
            f"{_range(rz['circle_speed_m_s'])} m/s). The figure-eight and the test starts are never trained on.",
            "",
            f"**Selection without the test conditions.** Every trained seed drives the same {sel['episodes']} "
            "validation scenarios drawn from the widest training distribution (random training starts, random "
            "circles and lines, GP posterior functions, randomised actuators); rule: "
            f"{sel['rule']}. The default TD3_1 (`td3_1`, the one stage 2 builds on) is {how}.",
            "",
            _table(["variant", "validation: settled", "median settling step", "settled per seed"], val),
            "",
            "Every variant on every backend (settled fraction and median settling step over seeds × noise runs):",
            "",
            _table(
                [
                    "controller",
                    "seeds",
                    "backend",
                    "(0, 0): settled",
                    "(0, 0): median",
                    "(2.2, 0.1): settled",
                    "(2.2, 0.1): median",
                ],
                rows,
            ),
            "",
        ]
    )


def contacts_text(run: Run) -> str:
    """How contacts are counted, and which method touches the others most on the true plant."""
    s2 = run.stage2
    r = run.cfg.robot.body_radius_m
    worst = max(s2["methods"], key=lambda m: s2[m]["plant"]["contacts"])
    d = s2[worst]["plant"]
    return (
        f"Two robots touch when their centres are closer than {2 * r * 1000:.0f} mm (two body radii); "
        "the leader counts. "
        "Contacts are onsets summed over robot pairs, the median over runs of each run's mean per episode; the closest "
        f"distance is the minimum over every episode. On the true plant ({run.cfg.plant.backend}) "
        + (
            f"the most contacts come from {worst}: {d['contacts']:.1f} per episode, closest centres "
            f"{d['closest_m'] * 1000:.1f} mm."
            if d["contacts"] > 0
            else "no method's robots touch."
        )
    )


def contacts_section(run: Run) -> str:
    """The collisions table of stage 2 (true plants only: the GP models have no bodies)."""
    s2 = run.stage2
    rows = [
        [m, b, f"{d['contacts']:.1f}", f"{d['contact_s']:.2f}", f"{d['closest_m']:.4f}"]
        for m in s2["methods"]
        for b in BACKENDS
        if b in s2[m] and b != "gp"
        for d in [s2[m][b]]
    ]
    head = ["method", "backend", "contacts per episode", "time in contact (s)", "closest centres (m)"]
    return "\n".join(["### Collisions", "", contacts_text(run), "", _table(head, rows)])


def stage2_section(run: Run) -> str:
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
    res = []
    for label, per in run.evaluate["residual"].items():
        for b, imp in per.items():
            res.append(
                [
                    label.replace("_", " "),
                    b,
                    f"{imp['e_c_reduction_pct_median']:+.2f} %",
                    f"{imp['e_c_reduction_pct_ci95'][0]:+.2f} … {imp['e_c_reduction_pct_ci95'][1]:+.2f}",
                    f"{imp['total_reward_delta_median']:+.3f}",
                    f"{imp['total_reward_delta_ci95'][0]:+.3f} … {imp['total_reward_delta_ci95'][1]:+.3f}",
                    str(len(imp["seeds"])),
                ]
            )
    return "\n".join(
        [
            "## Stage 2: formation with TD3_2 compensation",
            "",
            "![Fig. 5 analogue](figures/stage2_fig5.png)",
            "",
            "![Fig. 8 analogue](figures/stage2_fig8.png)",
            "",
            "![Fig. 8 analogue on the plant](figures/stage2_fig8_plant.png)",
            "",
            "![Fig. 9 analogue](figures/stage2_fig9.png)",
            "",
            _table(
                [
                    "method",
                    "backend",
                    "runs",
                    "total reward",
                    "mean e_d (m)",
                    "mean e_c (m)",
                    "mean e_c, k ≤ 960 (m)",
                    "final e_d (m)",
                ],
                rows,
            ),
            "",
            contacts_section(run),
            "",
            "### The residual-policy question: does TD3_2 need the TD3_1 action?",
            "",
            _table(
                ["TD3_2 input", "backend", "e_c reduction vs TD3_1", "95% CI", "total reward gain", "95% CI", "seeds"],
                res,
            ),
            "",
        ]
    )


def _turns(clockwise_fraction: float) -> str:
    """How the randomised variant's circles turn, in words."""
    if clockwise_fraction <= 0:
        return "counter-clockwise"
    if clockwise_fraction >= 1:
        return "clockwise"
    return f"clockwise with probability {clockwise_fraction:g}, else counter-clockwise,"


def generalisation_section(run: Run) -> str:
    gen = run.evaluate["generalisation"]
    meta = gen["grid"]
    rows = [
        [p, fam, pct(d["settled_fraction"]), fmt(d["settling_step_median"]), str(d["n_runs"])]
        for p, per in gen["paths"].items()
        for fam, d in per.items()
    ]
    return "\n".join(
        [
            "## Generalisation: start poses and leader paths",
            "",
            f"{meta['n_starts']} starts: a {meta['n']} × {meta['n']} grid over "
            f"x ∈ [{meta['x_m'][0]:g}, {meta['x_m'][1]:g}] "
            f"m, y ∈ [{meta['y_m'][0]:g}, {meta['y_m'][1]:g}] m, each with headings "
            f"{', '.join(f'{h:.2f}' for h in meta['headings_rad'])} rad; GP backend; "
            "a learned family counts every seed.",
            "",
            _table(["path", "controller", "settled", "median settling step", "runs"], rows),
            "",
            plant_grid_text(gen),
            reachability_text(run),
            "![generalisation heat maps](figures/evaluate_generalisation.png)",
            "",
            validation_text(run),
        ]
    )


def plant_grid_text(gen: dict) -> str:
    """The start grid of ``evaluate.grid.plant_paths`` on the true plant (empty when there are none)."""
    plant = gen.get("plant")
    if not plant or not plant["paths"]:
        return ""
    rows = [
        [p, fam, pct(d["settled_fraction"]), fmt(d["settling_step_median"]), str(d["n_runs"])]
        for p, per in plant["paths"].items()
        for fam, d in per.items()
    ]
    runs = "one noise realisation" if plant["noise_runs"] == 1 else f"{plant['noise_runs']} noise realisations"
    return "\n".join(
        [
            f"The same starts on the true plant ({plant['backend']}), {runs} per start:",
            "",
            _table(["path", "controller", "settled", "median settling step", "runs"], rows),
            "",
        ]
    )


def reachability_text(run: Run) -> str:
    """Whether the evaluated robot can keep up with each path, on its GP model and as the true robot."""
    r = run.evaluate.get("reachability")
    if not r:
        return ""
    top = r["top_speed_m_s"]
    rows = [
        [
            p,
            f"{d['peak_speed_m_s']:.3f}",
            f"{d['gp']['outrun_s']:.1f} s, {100 * d['gp']['lag_bound_m']:.1f} cm",
            f"{d['true_steady_state']['outrun_s']:.1f} s, {100 * d['true_steady_state']['lag_bound_m']:.1f} cm",
        ]
        for p, d in r["paths"].items()
    ]
    return "\n".join(
        [
            "### Can the robot keep up with the path?",
            "",
            f"Within the ±{r['action_range']:g} rad/s action range, {r['robot']} drives at most "
            f"{top['gp']:.3f} m/s on its GP model and {top['true_steady_state']:.3f} m/s as the true robot "
            "(the steady state of the plant's actuators, which the physics reaches when a command is held). "
            "Where the target moves faster, every controller falls behind. The *outrun bound* B is the largest "
            "gap the target opens over any time window, |p(t1) − p(t0)| − v_max (t1 − t0): whatever the "
            "controller, some error reaches at least B / 2, and a controller that is on the target when the "
            f"window opens ends it at least B behind (the settling tolerance is {100 * r['settle_tol_m']:g} cm).",
            "",
            _table(
                ["path", "peak target speed (m/s)", "outrun on the GP: time, B", "outrun as the true robot: time, B"],
                rows,
            ),
            "",
        ]
    )


def validation_text(run: Run) -> str:
    """Every compared controller on the validation scenarios that chose TD3_1's training dynamics."""
    val = run.evaluate.get("validation")
    if not val:
        return ""
    rows = [
        [fam, pct(d["settled_fraction"]), fmt(d["settling_step_median"]), str(d["n_runs"])]
        for fam, d in val["families"].items()
    ]
    return "\n".join(
        [
            "### The training distribution: the validation scenarios",
            "",
            f"The {val['episodes']} validation scenarios that chose TD3_1's training dynamics (a random training "
            "start, a random circle or line, one GP posterior function of a random training robot, a random gain "
            "per wheel and command delay, with the ranges of the randomised variant; never the test starts or the "
            "figure-eight), driven by every compared controller. Selection used them for the three variants only; "
            "here they show where each controller stands on the conditions the learned ones trained for. A learned "
            "family counts every seed.",
            "",
            _table(["controller", "settled", "median settling step", "runs"], rows),
            "",
        ]
    )


def adapt_section(run: Run) -> str:
    """When a robot changes: the GP's held-out error and the controllers' settling against the new data."""
    a = run.adapt
    rows = []
    for label, per_f in a["controllers"].items():
        gp = a["gp"][label]
        for fam, per_n in per_f.items():
            for n, conds in per_n.items():
                refit = gp["budgets"].get(n)
                err = gp["old"] if refit is None else refit["errors"][refit["chosen"]]
                rows.append(
                    [label, fam, n, "old" if refit is None else refit["chosen"], f"{err['score']:.3f}"]
                    + [pct(conds[s]["settled_fraction"]) for s in (*STARTS, *run.cfg.adapt.paths)]
                    + [fmt(conds[s]["settling_step_median"]) for s in STARTS]
                )
    one = [
        f"{d['seconds'].get('5000', float('nan')):.0f}"
        for d in a["finetune_seconds"]
        if d["n"] == 100 and "5000" in d["seconds"]
    ]
    refit100 = [g["budgets"]["100"]["refit_seconds"] for g in a["gp"].values() if "100" in g["budgets"]]
    return "\n".join(
        [
            "## When a robot changes: new data, a refitted GP, a fine-tuned TD3_1",
            "",
            f"On {a['robot']}, true plant, dwell settling, {len(a['seeds'])} TD3_1 seeds "
            f"({a['profile']} profile). Changes: "
            + "; ".join(f"`{k}` = {change_text(v)}" for k, v in a["changes"].items())
            + f". New samples N in {a['new_samples']} (the stage-01 protocol on the changed robot). Every "
            f"TD3_1 seed is fine-tuned for M in {a['finetune_steps']} learning steps at "
            + "; ".join(f"N in {ns} for `{k}`" for k, ns in a["finetune_at"].items())
            + "; elsewhere the grid has the refit, MPPI on it, Kanayama and the un-adapted TD3_1. "
            f"{a['eval_episodes']} noise run(s) per seed, start and path. The refit is the better on a held-out "
            "grid of the changed robot of: the new samples alone (`new_only`), or beside the most recent "
            f"{run.cfg.adapt.keep_old} old ones (`windowed`).",
            "",
            "For reference, the stage-02 GP has error "
            f"{a['gp_unchanged']['score']:.3f} (RMSE {a['gp_unchanged']['rmse_v']:.3f} m/s, "
            f"{a['gp_unchanged']['rmse_omega']:.2f} rad/s) on the same held-out grid driven on the unchanged "
            "robot, the one it was fitted to.",
            "",
            "![data efficiency](figures/adapt_data_efficiency.png)",
            "",
            _table(
                ["change", "controller", "N", "GP", "GP held-out error"]
                + [f"settled ({s})" for s in (*STARTS, *run.cfg.adapt.paths)]
                + [f"median step ({s})" for s in STARTS],
                rows,
            ),
            "",
            "One adaptation at N = 100, M = 5000 on one core: refit (both candidates) "
            + (f"{max(refit100):.1f} s" if refit100 else "n/a")
            + ", fine-tuning "
            + (f"{min(one)}-{max(one)} s" if one else "n/a")
            + " per seed.",
            "",
        ]
    )


def robustness_section(run: Run) -> str:
    rob = run.evaluate["robustness"]
    c = rob["conditions"]
    rows1 = [
        [
            sweep,
            label,
            fam,
            pct(st["origin"]["settled_fraction"]),
            pct(st["untrained"]["settled_fraction"]),
            f"{st['origin']['iae_median']:.3f}",
            f"{st['origin']['final_error_median']:.3f}",
        ]
        for sweep, per in rob["stage1"].items()
        for label, fams in per.items()
        for fam, st in fams.items()
    ]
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
    return "\n".join(
        [
            "## Robustness on the true plant",
            "",
            f"On the {c['plant']} plant. Sweeps: speed-noise std {c['noise_fracs']} of the value; physical changes "
            + "; ".join(f"`{k}` = {change_text(v)}" for k, v in c["changes"].items())
            + f"; hardest = {change_text(c['hardest'])}. Swapped builds: each robot really has the build of "
            f"{c['mismatch']}.",
            "",
            "![robustness](figures/evaluate_robustness.png)",
            "",
            "Stage 1:",
            "",
            _table(
                [
                    "sweep",
                    "level",
                    "controller",
                    "settled (origin)",
                    "settled (untrained)",
                    "IAE origin (m·s)",
                    "final error origin (m)",
                ],
                rows1,
            ),
            "",
            "Stage 2 (mean e_c in m):",
            "",
            _table(["sweep", "level", *meths, "GPTD3 e_c reduction"], rows2),
            "",
        ]
    )


def setting_section(run: Run) -> str:
    """The scenario of this run, from its configuration; the method itself is in docs/method.md."""
    cfg = run.cfg
    r, s1, s2, rw = cfg.robot, cfg.stage1, cfg.stage2, cfg.stage1.reward
    return "\n".join(
        [
            "## The setting of this run",
            "",
            "The method, every reading of the paper's formulas and the reasons for our choices are in "
            "[`docs/method.md`](../docs/method.md). This run used:",
            "",
            f"* Khepera I geometry: r = {r.wheel_radius_m * 1000:.1f} mm, L = {r.axle_length_m * 1000:.0f} mm, wheel "
            f"limit {r.wheel_limit_rad_s:g} rad/s; {len(cfg.robot_names)} robots with hidden physical builds (motor "
            "strength, torque limit, wheel friction, tyre wear, payload) on the "
            + (
                f"MuJoCo physics plant (timestep {cfg.plant.physics.timestep_s * 1000:g} ms)"
                if cfg.plant.backend == "mujoco"
                else "kinematic plant"
            )
            + f"; {cfg.data.n_samples} samples per robot, each the mean over the second half of a "
            f"{cfg.data.hold_s:g} s hold, with {cfg.plant.speed_noise_frac:.0%} speed noise.",
            f"* Episodes of {cfg.scenario.episode_steps} physics steps of {cfg.scenario.dt_s:g} s, control every "
            f"{cfg.scenario.control_every} steps; leader path `{cfg.scenario.path}`.",
            f"* Stage-1 reward `{rw.variant}` (k_e = {rw.k_e:g}); TD3_1 range ±{s1.action_range:g}, {s1.total_steps} "
            f"learning steps per seed; stage 2: TD3_2 range ±{s2.action_range:g}, "
            f"k_d2 = {s2.k_d2:g}, k_c = {s2.k_c:g}, "
            f"{s2.total_steps} formation steps per run.",
            "",
        ]
    )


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
    return ", ".join(parts) or "unchanged"


def not_reproduced_section(claims: list[dict]) -> str:
    items = [
        f"* **{c['claim']}** — paper: {c['paper']}; ours: {c['ours']}. {c['why_not']}".rstrip()
        for c in claims
        if c["held"] is False
    ]
    body = "\n".join(items) if items else "Every claim we could compare held under its criterion."
    return "\n".join(["## What did not reproduce, and what the numbers show", "", body, ""])


MOTOR_LABELS = {"webots": "Webots motors (the paper's robot)", "torque_limited": "torque-limited motors"}


def motors_table(run: Run) -> str:
    """Per robot and motor model: how well a one-hold sample measures the steady response, and why."""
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
    return _table(head, rows)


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


def motors_section(run: Run, claims: list[dict], previous: list[dict] | None) -> str:
    """The plant's motors, measured, and (when a previous run is kept) every claim before and after."""
    if not run.data.get("motor_response"):
        return ""
    d = run.cfg.data
    out = [
        "## The plant's motors",
        "",
        "Each robot's motors measured on the physics plant under both motor models (the run uses one, "
        f"`plant.motors`). The hold-sample bias is the mean square of a {d.hold_s:g} s-hold sample, driven one "
        f"after the other over the {d.test_grid_n} x {d.test_grid_n} test grid, minus the command's steady "
        "response, over the sensor-noise variance.",
        "",
        motors_table(run),
        "",
        motors_text(run),
        "",
    ]
    if previous:
        before = "previous run on the torque-limited plant"
        out += [
            "### Every claim on the torque-limited plant of the previous run and on this one",
            "",
            "The previous run's metrics are kept in `reports/previous/torque_limited/`.",
            "",
            previous_claims_table(claims, previous, before),
            "",
        ]
    return "\n".join(out)


def render_report(
    run: Run, claims: list[dict], timings: dict, previous: list[dict] | None = None, reps: list[Run] | None = None
) -> str:
    """``reports/REPORT.md``."""
    return "\n".join(
        [
            "# GPTD3 reproduction report",
            "",
            "Generated by the `report` stage (`notebooks/07_report.ipynb`) from `reports/metrics/*.json`; "
            "do not edit by "
            "hand. Rerun with `dvc repro`.",
            "",
            render_results(run, claims, timings),
            motors_section(run, claims, previous),
            gp_section(run),
            settling_section(run),
            stage1_section(run),
            training_dynamics_section(run),
            stage2_section(run),
            generalisation_section(run),
            robustness_section(run),
            adapt_section(run),
            "## Findings beyond the paper",
            "",
            findings(run, reps),
            "",
            setting_section(run),
            not_reproduced_section(claims),
            "## Timings",
            "",
            timings_markdown(timings),
            "",
        ]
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
