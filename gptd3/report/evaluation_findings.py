"""The findings over the evaluation stages' conditions: the start grids, the keeping-up bound, the validation set,
robustness, adaptation, the formation learners and the state-aware GP.

As in :mod:`gptd3.report.tracking_findings`: each finding is ``(run) -> Finding`` (None without its metrics),
its facts computed here, its conclusion short labels, its sentence the macro of the same name in
``reports/templates/findings.md.j2``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from gptd3.evaluation.adapt import MAX_M, MAX_N, RATIO, SETTLED, planner_recovery, recovery
from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.report.runs import Run
from gptd3.report.tracking_findings import Finding, all_in, per_start, settled_sum, start_poses, wins_of


def classical_formation(run: Run) -> Finding | None:
    """The classical formation law against GPTD3 in the GP models: reward, slot error and formation error."""
    s2 = run.stage2
    if not all_in(("classical", "gptd3", "td3"), s2["methods"]):
        return None
    c, g = s2["classical"]["gp"], s2["gptd3"]["gp"]
    facts = {"classical": c, "gptd3": g, "td3": s2["td3"]["gp"]}
    both = c["total_reward_median"] >= g["total_reward_median"] and c["mean_e_c"] > g["mean_e_c"]
    return Finding(facts, {"classical_reward_gptd3_shape": both})


def generalisation(run: Run) -> Finding:
    """The settled fractions over the start grid per leader path (numbers only)."""
    return Finding({"path": run.cfg.scenario.path, "paths": run.evaluate["generalisation"]["paths"]}, {})


SLOWER_GP = 0.97
"""The GP robot counts as slower than the true one below this share of its top speed."""


def _outrun(p: str, d: dict, tol: float, gen: dict) -> tuple[dict, dict]:
    """One path whose target outruns the GP robot: the facts and what they conclude."""
    b_true = d["true_steady_state"]["lag_bound_m"]
    facts = {
        "path": p,
        "peak_speed": d["peak_speed_m_s"],
        "outrun_s": d["gp"]["outrun_s"],
        "gap_cm": 100 * d["gp"]["lag_bound_m"],
        "tol_cm": 100 * tol,
        "true_gap_cm": 100 * b_true,
        "grid": None,
    }
    concl: dict[str, Any] = {"path": p, "true_keeps_up": b_true <= tol, "true_gap": b_true > 0, "more_often": None}
    plant = gen.get("plant", {"paths": {}})
    if p in plant["paths"] and p in gen["paths"]:
        on = plant["paths"][p]
        rows = [(fam, gen["paths"][p][fam]["settled_fraction"], dd["settled_fraction"]) for fam, dd in on.items()]
        facts["grid"] = {"backend": plant["backend"], "rows": rows, "high": None, "low": None}
        if "mppi" in on and "kanayama" in on:
            k, m = on["kanayama"]["settled_fraction"], on["mppi"]["settled_fraction"]
            if k != m:
                concl["more_often"] = "kanayama" if k > m else "mppi"
                facts["grid"].update(high=max(k, m), low=min(k, m))
    return facts, concl


def reachability(run: Run) -> Finding | None:
    """How fast the robot can drive on its GP and as the true robot, and the paths whose target outruns it by
    more than the settling tolerance."""
    r = run.evaluate.get("reachability")
    if not r:
        return None
    top, tol, gen = r["top_speed_m_s"], r["settle_tol_m"], run.evaluate["generalisation"]
    outrun = [_outrun(p, d, tol, gen) for p, d in r["paths"].items() if d["gp"]["lag_bound_m"] > tol]
    gp_slower = top["gp"] < SLOWER_GP * top["true_steady_state"]
    facts = {"action_range": r["action_range"], "robot": r["robot"], "top": top, "paths": [f for f, _ in outrun]}
    return Finding(facts, {"gp_slower": gp_slower, "outrun": [c for _, c in outrun]})


def validation(run: Run) -> Finding | None:
    """The validation set: every controller's settled share, the most often settled, and the residual TD3_1
    against Kanayama alone."""
    val = run.evaluate.get("validation")
    if not val:
        return None
    fams = val["families"]
    correction, points = None, None
    if all_in(("td3_residual", "kanayama"), fams):
        diff = 100 * (fams["td3_residual"]["settled_fraction"] - fams["kanayama"]["settled_fraction"])
        correction, points = ("more" if diff > 0 else "less" if diff < 0 else "as often"), abs(diff)
    facts = {
        "n_feasible": next(iter(fams.values())).get("n_feasible", val["episodes"]),
        "episodes": val["episodes"],
        "settled": {f: d["settled_fraction"] for f, d in fams.items()},
        "points": points,
    }
    most = max(fams, key=lambda f: fams[f]["settled_fraction"])
    conclusion = {"most_settled": most, "correction": correction}
    speed = {f: {"iqm": d["speed_iqm"], "ci95": d["speed_iqm_ci95"]} for f, d in fams.items() if "speed_iqm" in d}
    facts["speed"] = speed or None
    facts["improvement"] = [
        (f, BASELINE_NAMES[b], p["speed"]) for f, by in val.get("improvement", {}).items() for b, p in by.items()
    ]
    if speed:
        conclusion["fastest"] = max(speed, key=lambda f: speed[f]["iqm"])
    return Finding(facts, conclusion)


BASELINE_NAMES = {"kanayama": "Kanayama", "mppi": "GP-MPPI"}
"""How the validation finding names the baselines of the probability of improvement."""


def robustness(run: Run) -> Finding:
    """Each controller under the physical change that hurts it most, in the hardest case and over the noise
    sweep, and whether TD3_1 settles more often than every other controller under any change."""
    rob = run.evaluate["robustness"]
    s1 = rob["stage1"]
    fams = list(s1["hardest"]["hardest"])
    rows = []
    for f in fams:
        worst = min(s1["change"], key=lambda c, f=f: settled_sum(s1["change"][c][f]))
        noise = [x for d in s1["noise"].values() for x in per_start(d[f], "settled_fraction")]
        rows.append(
            {
                "name": f,
                "worst_change": worst,
                "worst": per_start(s1["change"][worst][f], "settled_fraction"),
                "hardest": per_start(s1["hardest"]["hardest"][f], "settled_fraction"),
                "noise_low": min(noise),
                "noise_high": max(noise),
            }
        )
    wins = wins_of(s1["change"], "td3_1", [f for f in fams if f != "td3_1"])
    facts = {
        "plant": rob["conditions"]["plant"],
        "rows": rows,
        "wins": {c: per_start(s1["change"][c]["td3_1"], "settled_fraction") for c in wins},
    }
    return Finding(facts, {"td3_1_best_under_a_change": bool(wins)})


def _fractions(frac: dict) -> list:
    """A ``{start: fraction}`` mapping as a list in start order."""
    return [frac[s] for s in STARTS]


def _adapt_outcome(a: dict, label: str) -> dict:
    """One changed robot: Kanayama's settled fractions, TD3_1's recovery (:func:`gptd3.evaluation.adapt.recovery`:
    its cheapest budget that meets the criterion, else its best) and MPPI's on the refitted GP
    (:func:`gptd3.evaluation.adapt.planner_recovery`, with its best where it never recovers); whether the planner
    recovers with no more data than TD3_1's best budget (the policy limits TD3_1)."""
    r, p = recovery(a, label), planner_recovery(a, label)
    best = r["best"] if r["first"] is None else None
    shown = r["first"] or r["best"]
    return {
        "label": label,
        "kanayama": _fractions({s: a["controllers"][label]["kanayama"]["0"][s]["settled_fraction"] for s in STARTS}),
        "unadapted": _fractions(r["unadapted"]),
        "planner_first": p["first"],
        "planner_old": _fractions(p["settled"][0]) if p["first"] is not None else None,
        "planner_best": None if p["first"] is not None else _fractions(max(p["settled"].values(), key=_min_value)),
        "td3_1": shown and {"n": shown["n"], "m": shown["m"], "settled": _fractions(shown["settled"])},
        "recovered": r["first"] is not None,
        "policy_limits": bool(best and p["first"] is not None and p["first"] <= best["n"]),
    }


def _min_value(d: dict) -> float:
    return min(d.values())


def adaptation(run: Run) -> Finding | None:
    """Per changed robot, whether a refit and fine-tuning bring TD3_1 back and MPPI on the refitted GP, and where
    the planner recovers while TD3_1 does not (its policy, not the model, limits it)."""
    outcomes = [_adapt_outcome(run.adapt, label) for label in run.adapt["controllers"]]
    if not outcomes:
        return None
    unchanged = per_start(run.stage1["td3_1"], "settled_fraction", "plant")
    limits = [o["label"] for o in outcomes if o["policy_limits"]]
    facts = {
        "starts": start_poses(run),
        "settled_pct": 100 * SETTLED,
        "ratio_limit": RATIO,
        "max_n": MAX_N,
        "max_m": MAX_M,
        "outcomes": outcomes,
        "unchanged": unchanged,
    }
    conclusion = {
        "td3_1_recovers": [o["label"] for o in outcomes if o["recovered"]],
        "planner_recovers": [o["label"] for o in outcomes if o["planner_first"] is not None],
        "policy_limits": limits,
        "unchanged_below": min(unchanged) < SETTLED,
    }
    return Finding(facts, conclusion)


def residual_finding(w: dict, wo: dict) -> Finding:
    """TD3_2 with vs without the TD3_1 action in its input, paired on the seeds both were trained with: which
    does better on every seed, or neither."""
    common = [s for s in wo["seeds"] if s in w["seeds"]]
    if not common:  # a redraw or a seed set may keep no seed both ran: nothing to pair, so it cannot be read
        raise ValueError("residual: no seed trained both with and without the TD3_1 action")
    w_c = [w["e_c_reduction_pct"][w["seeds"].index(s)] for s in common]
    wo_c = [wo["e_c_reduction_pct"][wo["seeds"].index(s)] for s in common]
    diffs = [a - b for a, b in zip(w_c, wo_c, strict=True)]
    better = None  # the sign changes between seeds
    if diffs and all(d > 0 for d in diffs):
        better = "with"
    elif diffs and all(d < 0 for d in diffs):
        better = "without"
    facts = {"seeds": common, "median_with": float(np.median(w_c)), "median_without": float(np.median(wo_c))}
    return Finding({**facts, "diffs": diffs}, {"better_on_every_seed": better})


def residual(run: Run) -> Finding | None:
    """:func:`residual_finding` on the GP models' metrics of both TD3_2 variants, where both ran."""
    res = run.evaluate["residual"]
    w, wo = res["with_action"].get("gp"), res["without_action"].get("gp")
    return residual_finding(w, wo) if w and wo else None


def hardest_formation(run: Run) -> Finding | None:
    """How TD3_2 changes e_c under the hardest plant, relative to TD3_1 alone (numbers only)."""
    imp = run.evaluate["robustness"]["stage2"]["hardest"]["hardest"].get("improvement")
    return Finding({"e_c_change_pct": -imp["e_c_reduction_pct_median"]}, {}) if imp else None


def _control(d: dict) -> dict:
    """One controller on one GP of stage 07: settled fractions and medians from both starts, and per grid path."""
    return {
        "settled": per_start(d["starts"], "settled_fraction"),
        "medians": per_start(d["starts"], "settling_step_median"),
        "grid": [(p, g["settled_fraction"]) for p, g in d["grid"].items()],
    }


def _state_gp_motors(motors: str, sg: dict) -> dict:
    """The state-aware GP against the paper's on one motor model: the spans of both one-step errors over the noise
    and of their ratio, on how many robot-outputs the state-aware GP is outside the paper's interval, both GP
    robots' top speeds and the controllers on each."""
    base, aware = list(sg["inputs"])
    per = sg["gp"][motors]
    pairs = [
        (per[base]["one_step"][r][o], per[aware]["one_step"][r][o])
        for r in per[base]["one_step"]
        for o in ("v", "omega")
    ]
    ratios = [b["mse"] / a["mse"] for b, a in pairs]
    control = sg["control"][motors]
    return {
        "motors": motors,
        "aware": _span([a["mse_over_noise"] for _, a in pairs]),
        "base": _span([b["mse_over_noise"] for b, _ in pairs]),
        "ratio": _span(ratios),
        "better": sum(a["mse"] < b["mse_ci95"][0] for b, a in pairs),
        "worse": sum(a["mse"] > b["mse_ci95"][1] for b, a in pairs),
        "n_pairs": len(pairs),
        "speed": {k: per[i]["top_speed_m_s"]["gp_over_true"] for k, i in (("base", base), ("aware", aware))},
        "control": {k: {f: _control(d) for f, d in control[i].items()} for k, i in (("base", base), ("aware", aware))},
    }


def _span(xs: list[float]) -> tuple[float, float]:
    return min(xs), max(xs)


def state_gp_finding(run: Run) -> Finding | None:
    """Stage 07's finding: the state-aware GP against the paper's on each motor model (None without its metrics).
    It compares models, and GP-MPPI on them (deterministic); the TD3_1 numbers rest on a few seeds and are stated
    as such, not concluded on, so it has no conclusion and no stability."""
    sg = run.state_gp
    if not sg:
        return None
    facts = {
        "starts": start_poses(run),
        "n_td3_seeds": len(sg["td3_seeds"]),
        "motors": [_state_gp_motors(m, sg) for m in sg["gp"]],
    }
    return Finding(facts, {})
