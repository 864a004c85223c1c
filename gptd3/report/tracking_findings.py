"""The findings about the stage-1 controllers on the test starts: what the metrics show, and what they conclude.

Each finding is ``(run) -> Finding`` (None when the metrics it needs are absent): the numbers its sentence
shows (``facts``, every difference, ratio and ranking computed here) and what it concludes (``conclusion``,
short labels by name: which controller settles most often, "more" or "fewer", whether one is better
anywhere). Its bullet is the macro of the same name in ``reports/templates/findings.md.j2``, which words the
facts and branches on the conclusion; nothing here writes a sentence. What a seed redraw may change without
changing the finding (which condition hurts a controller most, the list of metrics it wins on) is a fact,
never part of the conclusion. :mod:`gptd3.report.findings` lists every finding and measures their stability;
this module also holds the helpers the findings of :mod:`gptd3.report.evaluation_findings` share.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.report.runs import Run


@dataclass(frozen=True)
class Finding:
    """One finding of one run.

    Attributes:
        facts: What its sentence shows, every number computed (the macro formats them).
        conclusion: What it concludes, as short labels by name; the seed redraws compare these, never the text.
    """

    facts: dict
    conclusion: dict


def start_poses(run: Run) -> list:
    """The test starts' poses, as the findings name them (``|point`` formats one)."""
    return [run.cfg.scenario.starts[s] for s in STARTS]


def per_start(d: dict, key: str, backend: str | None = None) -> list:
    """``d[start][backend][key]`` (``d[start][key]`` without a backend) from each test start."""
    return [(d[s][backend] if backend else d[s])[key] for s in STARTS]


def settled_sum(d: dict, backend: str | None = None) -> float:
    """Settled fractions from both starts, summed: how often a controller settles under one condition."""
    return sum(per_start(d, "settled_fraction", backend))


def wins_of(conds: dict, fam: str, others: list[str]) -> list[str]:
    """The conditions under which ``fam`` settles more often (both starts) than each of ``others``."""
    return [
        c
        for c, d in conds.items()
        if fam in d and all(o in d and settled_sum(d[fam]) > settled_sum(d[o]) for o in others)
    ]


def all_in(names, collection) -> bool:
    """Whether every one of ``names`` ran (is in ``collection``, e.g. ``stage1.json``'s families)."""
    return set(names) <= set(collection)


def kanayama_vs_td3_1(run: Run) -> Finding | None:
    """TD3_1 and Kanayama on the GP models, and whether Kanayama settles from both starts where PID settles from
    neither."""
    s1 = run.stage1
    if not all_in(("td3_1", "kanayama", "pid"), s1["families"]):
        return None
    t, k, p = s1["td3_1"], s1["kanayama"], s1["pid"]
    contrast = min(per_start(k, "settled_fraction", "gp")) == 1 and max(per_start(p, "settled_fraction", "gp")) == 0
    facts = {
        "starts": start_poses(run),
        "td3_1": per_start(t, "settling_step_median", "gp"),
        "kanayama": per_start(k, "settling_step_median", "gp"),
        "iae_td3_1": t["origin"]["gp"]["iae_median"],
        "iae_kanayama": k["origin"]["gp"]["iae_median"],
    }
    return Finding(facts, {"kanayama_both_pid_neither": contrast})


def _on_plant(d: dict) -> dict:
    """A controller's settled fractions and median settling steps on the true plant, per start."""
    return {
        "settled": per_start(d, "settled_fraction", "plant"),
        "medians": per_start(d, "settling_step_median", "plant"),
    }


def model_based(run: Run) -> Finding | None:
    """GP-MPPI against TD3_1 and Kanayama on the true plant, and which settles most often."""
    s1 = run.stage1
    fams = [f for f in ("mppi", "td3_1", "kanayama") if f in s1["families"]]
    if "mppi" not in fams:
        return None
    facts = {"plant": run.cfg.plant.backend, "starts": start_poses(run), "rows": {f: _on_plant(s1[f]) for f in fams}}
    return Finding(facts, {"most_settled": max(fams, key=lambda f: settled_sum(s1[f], "plant"))})


def value_of_gp(run: Run) -> Finding | None:
    """TD3_1 trained in the GP models against trained in the nominal model; where both always settle, whether the
    nominal-model policy needs more steps or fewer."""
    ab = run.evaluate["stage1_ablations"]
    if "td3_1_nominal" not in ab:
        return None
    g, n = _on_plant(ab["td3_1"]), _on_plant(ab["td3_1_nominal"])
    ratios, steps = None, None
    if min(g["settled"] + n["settled"]) >= 1:
        ratios = [b / a for a, b in zip(g["medians"], n["medians"], strict=True)]
        steps = "more" if min(ratios) > 1 else ("fewer" if max(ratios) < 1 else "about as many")
    facts = {"starts": start_poses(run), "gp": g, "nominal": n, "ratios": ratios}
    return Finding(facts, {"nominal_steps": steps})


SELECTED = {"train_dynamics": "td3_1", "residual_dynamics": "td3_residual"}
"""The selection records of ``stage1.json`` and the family each chose the training dynamics of."""

WEAK_MOTORS = "motor_both_0.7"
"""The robustness change the training-dynamics finding reads the learned controllers under (both motors weak)."""


def dynamics_choices(s1: dict) -> list[dict]:
    """Per selection of :data:`SELECTED` whose variants all ran: the variants, those that settle most often
    on the true plant (both starts) and the one the validation set chose."""
    out = []
    for key, fam in SELECTED.items():
        sel = s1.get(key)
        variants = [f"{fam}_{v}" for v in (sel or {}).get("variants", {})]
        if sel and set(variants) <= set(s1["families"]):
            score = {f: float(np.mean(per_start(s1[f], "settled_fraction", "plant"))) for f in variants}
            best = [f for f in variants if score[f] == max(score.values())]
            out.append({"family": fam, "variants": variants, "best": best, "chosen": f"{fam}_{sel['chosen']}"})
    return out


def training_dynamics(run: Run) -> Finding | None:
    """What the learned controllers train in: per selection the variants' settled fractions on the true plant and
    the variants that settle most often, beside the one validation chose."""
    s1 = run.stage1
    choices = dynamics_choices(s1)
    if not choices:
        return None
    for c in choices:
        c["settled"] = {f: per_start(s1[f], "settled_fraction", "plant") for f in c["variants"]}
        c["tie"], c["best_is_chosen"] = len(c["best"]) > 1, c["best"][0] == c["chosen"]
    rob = run.evaluate.get("robustness", {})
    weak = rob.get("stage1", {}).get("change", {}).get(WEAK_MOTORS)
    shown = ("td3_1", "td3_residual", "kanayama")
    facts = {"plant": run.cfg.plant.backend, "starts": start_poses(run), "choices": choices, "weak": None}
    if weak and all_in(shown, weak):
        facts["weak"] = {
            "strength_pct": 100 * min(rob["conditions"]["changes"][WEAK_MOTORS]["motor_strength"]),
            "settled": {f: per_start(weak[f], "settled_fraction") for f in shown},
        }
    return Finding(facts, {c["family"]: c["best"] for c in choices})


LEARNED = ("td3_1", "td3_residual", "td3_1_mean")
"""The learned stage-1 controllers the "best where" finding compares: the default TD3_1, the residual
TD3_1 and the paper's literal configuration (TD3_1 trained in the GP means)."""


def learned_conditions(run: Run) -> dict[str, dict]:
    """``{condition id: {"where": ..., "per": {family: {settled_fraction, settling_step_median}}}}`` for every
    condition where the learned controllers of :data:`LEARNED` all ran: each test start on the GP models and on
    the true plant (``where``: kind ``start``, backend and start pose), the figure-eight grid on both (``grid``),
    the validation set (``validation``)."""
    s1, ev = run.stage1, run.evaluate
    fams = [f for f in LEARNED if f in s1["families"]]
    out: dict = {}
    for b in ("gp", "plant"):
        for start, pose in zip(STARTS, start_poses(run), strict=True):
            where = {"kind": "start", "on": b, "start": pose}
            out[f"{b} {start}"] = {"where": where, "per": {f: s1[f][start][b] for f in fams}}
    gen = ev.get("generalisation", {})
    for b, per in (("gp", gen.get("paths", {})), ("plant", gen.get("plant", {}).get("paths", {}))):
        if "figure_eight" in per:
            grid = per["figure_eight"]
            out[f"grid {b}"] = {"where": {"kind": "grid", "on": b}, "per": {f: grid[f] for f in fams if f in grid}}
    val = ev.get("validation", {}).get("families", {})
    if val:
        out["validation"] = {"where": {"kind": "validation"}, "per": {f: val[f] for f in fams if f in val}}
    return {c: x for c, x in out.items() if len(x["per"]) > 1}


def learned_winners(conds: dict[str, dict], never: int) -> dict[str, str]:
    """Condition id -> the learned controller of :func:`learned_conditions` that settles most often there (ties:
    the lower median settling step, ``never`` for none), "none" for a full tie."""
    out = {}
    for cond, c in conds.items():
        per = c["per"]

        def key(f: str, per=per) -> tuple:
            m = per[f]["settling_step_median"]
            return (-per[f]["settled_fraction"], never if m is None else m)

        ranked = sorted(per, key=key)
        out[cond] = ranked[0] if key(ranked[0]) != key(ranked[1]) else "none"
    return out


def best_learned(run: Run) -> Finding | None:
    """Which learned controller is best under each condition: per winner the conditions it wins ("none", a full
    tie, last)."""
    conds = learned_conditions(run)
    if not conds:
        return None
    winners = learned_winners(conds, run.cfg.scenario.episode_steps + 1)
    wins: dict[str, list] = {}
    for cond, f in winners.items():
        wins.setdefault(f, []).append(conds[cond]["where"])
    facts = {
        "families": [f for f in LEARNED if f in run.stage1["families"]],
        "n_conditions": len(conds),
        "wins": sorted(wins.items(), key=lambda w: w[0] == "none"),
    }
    return Finding(facts, winners)


def _robustness_conditions(run: Run) -> dict[str, dict]:
    """``{condition id: {"where": {group, label}, "per": {family: per start}}}`` for every condition of the
    stage-1 robustness sweeps (physical changes, noise levels, the hardest case)."""
    rob = run.evaluate.get("robustness", {}).get("stage1", {})
    return {
        f"{group} {label}": {"where": {"group": group, "label": label}, "per": d}
        for group in ("change", "noise", "hardest")
        for label, d in rob.get(group, {}).items()
    }


def _better(run: Run, f: str, conds: dict) -> dict:
    """Where learned controller ``f`` is better than Kanayama on the true plant: lower IAE or RMSE after settling
    from a start, or more often settled under a robustness condition (``conds``: :func:`_robustness_conditions`)."""
    s1, k = run.stage1, run.stage1["kanayama"]
    metrics = []
    for start, pose in zip(STARTS, start_poses(run), strict=True):
        d, kd = s1[f][start]["plant"], k[start]["plant"]
        if d["iae_median"] < kd["iae_median"]:
            metrics.append({"what": "iae", "start": pose, "value": d["iae_median"], "kanayama": kd["iae_median"]})
        r, kr = d["rmse_median"], kd["rmse_median"]
        if r is not None and kr is not None and r < kr:
            metrics.append({"what": "rmse", "start": pose, "value": r, "kanayama": kr})
    won = wins_of({c: x["per"] for c, x in conds.items()}, f, ["kanayama"])
    wins = [{**conds[c]["where"], "settled": per_start(conds[c]["per"][f], "settled_fraction")} for c in won]
    return {"metrics": metrics, "conditions": wins}


def learned_vs_kanayama(run: Run) -> Finding | None:
    """How much slower (or faster) the learned controllers settle than Kanayama on the true plant, and whether they
    are better anywhere instead: integrated error, error after settling, robustness conditions."""
    s1 = run.stage1
    fams = [f for f in ("td3_1", "td3_residual") if f in s1["families"]]
    if "kanayama" not in s1["families"] or not fams:
        return None
    k, conds = _on_plant(s1["kanayama"]), _robustness_conditions(run)
    rows = []
    for f in fams:
        d = _on_plant(s1[f])
        ratios = [None if a is None or b is None else a / b for a, b in zip(d["medians"], k["medians"], strict=True)]
        rows.append({"name": f, **d, "ratios": ratios, "better": _better(run, f, conds)})
    facts = {"plant": run.cfg.plant.backend, "starts": start_poses(run), "kanayama": k, "rows": rows}
    better = {r["name"]: bool(r["better"]["metrics"] or r["better"]["conditions"]) for r in rows}
    return Finding(facts, {"better_somewhere": better})
