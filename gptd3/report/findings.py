"""The report's findings beyond the paper: sentences built from one run's metrics.

Each finding is ``(run) -> one bullet`` (or nothing, when the metrics it needs are absent). Those that read
a few numbers and word them are macros of ``reports/templates/findings.md.j2`` (:func:`_worded`); those that
rank, pair or search are functions here, and the helpers both share are the templates' filters. Whatever a
sentence concludes is chosen by the numbers: a comparison is worded by its sign, a conclusion appears only when
the condition it states holds. :func:`findings` then redraws the seeds (bootstrap replicates of the run,
:func:`gptd3.report.runs.replicates`) and reads each finding again on every replicate with its numbers blanked
(:func:`wording`): the share of redraws whose reading differs is the finding's flip probability, shown
beside it, and a finding that flips in more than 10 % of redraws is worded as undecided.
"""

from __future__ import annotations

import functools
import re
from collections.abc import Callable
from typing import Any

import jinja2
import numpy as np

from gptd3.evaluation.adapt import planner_recovery, recovery
from gptd3.evaluation.resample import flip_probability
from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.report.environment import ENVIRONMENT, pct, start_label, steps
from gptd3.report.runs import UNDECIDED_ABOVE, Run, replicates


def starts_text(run: Run) -> str:
    """Both test starts, as the ``a / b`` readings of the findings name them: ``(0, 0) / (2.2, 0.1)``."""
    return " / ".join(start_label(run, s) for s in STARTS)


def per_start(d: dict, key: str, backend: str | None = None) -> list:
    """``d[start][backend][key]`` (``d[start][key]`` without a backend) from each test start."""
    return [(d[s][backend] if backend else d[s])[key] for s in STARTS]


def _both(d: dict, backend: str | None = None) -> str:
    """The settled fractions from both starts: ``100% / 75%``."""
    return " / ".join(pct(x) for x in per_start(d, "settled_fraction", backend))


def _settled(d: dict, backend: str | None = None) -> float:
    """Settled fractions from both starts, summed: how often a controller settles under one condition."""
    return sum(per_start(d, "settled_fraction", backend))


def wins_of(conds: dict, fam: str, others: list[str]) -> list[str]:
    """The conditions under which ``fam`` settles more often (both starts) than each of ``others``."""
    return [
        c for c, d in conds.items() if fam in d and all(o in d and _settled(d[fam]) > _settled(d[o]) for o in others)
    ]


# the findings template's filters: the helpers above, and which family or condition settles most or least often
ENVIRONMENT.filters.update(
    starts_text=starts_text,
    per_start=per_start,
    both=_both,
    all_in=lambda names, collection: set(names) <= set(collection),
    most_settled=lambda names, per, backend: max(names, key=lambda f: _settled(per[f], backend)),
    argmax=lambda per, key: max(per, key=lambda f: per[f][key]),
    least_settled=lambda conds, fam: min(conds, key=lambda c: _settled(conds[c][fam])),
    wins_of=wins_of,
    pcts=lambda frac: " / ".join(pct(frac[s]) for s in STARTS),
)


@functools.cache
def _macros() -> Any:
    """The macros of ``findings.md.j2``."""
    return ENVIRONMENT.get_template("findings.md.j2").module


def _worded(name: str) -> Callable[[Run], str]:
    """The finding ``name`` of ``findings.md.j2``: ``(run) -> bullet``."""

    def finding(run: Run) -> str:
        return getattr(_macros(), name)(run)

    finding.__name__ = finding.__qualname__ = name
    return finding


kanayama_vs_td3_1 = _worded("kanayama_vs_td3_1")
model_based = _worded("model_based")
value_of_gp = _worded("value_of_gp")
classical_formation = _worded("classical_formation")
generalisation = _worded("generalisation")
reachability = _worded("reachability")
validation = _worded("validation")
hardest_formation = _worded("hardest_formation")
robustness = _worded("robustness")
training_dynamics = _worded("training_dynamics")
adaptation = _worded("adaptation")


def residual_finding(w: dict, wo: dict) -> str:
    """TD3_2 with vs without the TD3_1 action in its input, paired on the seeds both were trained with."""
    common = [s for s in wo["seeds"] if s in w["seeds"]]
    w_c = [w["e_c_reduction_pct"][w["seeds"].index(s)] for s in common]
    wo_c = [wo["e_c_reduction_pct"][wo["seeds"].index(s)] for s in common]
    diffs = [a - b for a, b in zip(w_c, wo_c, strict=True)]
    sign = 1 if all(d > 0 for d in diffs) else -1 if all(d < 0 for d in diffs) else 0
    return _macros().residual(common, float(np.median(w_c)), float(np.median(wo_c)), diffs, sign)


SELECTED = {"train_dynamics": "td3_1", "residual_dynamics": "td3_residual"}
"""The selection records of ``stage1.json`` and the family each chose the training dynamics of."""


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
            out.append({"variants": variants, "best": best, "chosen": f"{fam}_{sel['chosen']}"})
    return out


def adapt_outcomes(a: dict) -> list[dict]:
    """Per changed robot: Kanayama's settled fractions, TD3_1's recovery
    (:func:`gptd3.evaluation.adapt.recovery`), MPPI's on the refitted GP
    (:func:`gptd3.evaluation.adapt.planner_recovery`, with its best where it never recovers), and whether the
    planner recovers with no more data than TD3_1's best budget (the policy limits TD3_1)."""
    out = []
    for label, per_f in a["controllers"].items():
        r, p = recovery(a, label), planner_recovery(a, label)
        best = r["best"] if r["first"] is None else None
        out.append(
            {
                "label": label,
                "kanayama": {s: per_f["kanayama"]["0"][s]["settled_fraction"] for s in STARTS},
                "recovery": r,
                "planner": p,
                "planner_best": max(p["settled"].values(), key=lambda f: min(f.values()))
                if p["first"] is None
                else None,
                "policy_limits": bool(best and p["first"] is not None and p["first"] <= best["n"]),
            }
        )
    return out


ENVIRONMENT.filters.update(dynamics_choices=dynamics_choices, adapt_outcomes=adapt_outcomes)


LEARNED = ("td3_1", "td3_residual", "td3_1_mean")
"""The learned stage-1 controllers the "best where" finding compares: the default TD3_1, the residual
TD3_1 and the paper's literal configuration (TD3_1 trained in the GP means)."""


def learned_conditions(run: Run) -> dict[str, dict[str, dict]]:
    """``{condition: {family: {settled_fraction, settling_step_median}}}`` for every condition where the
    learned controllers of :data:`LEARNED` all ran: each test start on the GP models and on the true plant,
    the figure-eight grid on both, the validation set."""
    s1, ev = run.stage1, run.evaluate
    fams = [f for f in LEARNED if f in s1["families"]]
    out: dict = {}
    for b, name in (("gp", "GP"), ("plant", "plant")):
        for start in STARTS:
            out[f"{name} {start_label(run, start)}"] = {f: s1[f][start][b] for f in fams}
    gen = ev.get("generalisation", {})
    for where, per in (("GP", gen.get("paths", {})), ("plant", gen.get("plant", {}).get("paths", {}))):
        if "figure_eight" in per:
            grid = per["figure_eight"]
            out[f"figure-eight grid on the {where}"] = {f: grid[f] for f in fams if f in grid}
    val = ev.get("validation", {}).get("families", {})
    if val:
        out["validation set"] = {f: val[f] for f in fams if f in val}
    return {c: d for c, d in out.items() if len(d) > 1}


def learned_wins(conds: dict[str, dict[str, dict]], never: int) -> list[tuple[str, list[str]]]:
    """Per learned controller, the conditions of :func:`learned_conditions` where it settles most often (ties:
    the lower median settling step, ``never`` for none); a full tie counts for "none", last."""
    wins: dict[str, list[str]] = {}
    for cond, per in conds.items():

        def key(f: str, per=per) -> tuple:
            m = per[f]["settling_step_median"]
            return (-per[f]["settled_fraction"], never if m is None else m)

        ranked = sorted(per, key=key)
        wins.setdefault(ranked[0] if key(ranked[0]) != key(ranked[1]) else "none", []).append(cond)
    return sorted(wins.items(), key=lambda w: w[0] == "none")


ENVIRONMENT.filters.update(learned_conditions=learned_conditions, learned_wins=learned_wins)
ENVIRONMENT.globals["LEARNED"] = LEARNED
best_learned = _worded("best_learned")


def learned_vs_kanayama(run: Run) -> str:
    """How much slower (or faster) the learned controllers settle than Kanayama on the true plant, and where
    they are better instead: integrated error, error after settling, robustness conditions."""
    s1 = run.stage1
    fams = [f for f in ("td3_1", "td3_residual") if f in s1["families"]]
    if "kanayama" not in s1["families"] or not fams:
        return ""
    k = s1["kanayama"]
    conds = {}
    rob = run.evaluate.get("robustness", {}).get("stage1", {})
    for group in ("change", "noise", "hardest"):
        for label, d in rob.get(group, {}).items():
            conds[label if group != "noise" else f"noise {label}"] = d

    def ratio(f: str, start: str) -> str:
        a, b = s1[f][start]["plant"]["settling_step_median"], k[start]["plant"]["settling_step_median"]
        if a is None or b is None:
            return f"{steps(a)} vs {steps(b)}"
        return f"{steps(a)} vs {steps(b)} ({a / b:.2f}×)"

    def better(f: str) -> str:
        where = []
        for start in STARTS:
            name = start_label(run, start)
            d, kd = s1[f][start]["plant"], k[start]["plant"]
            if d["iae_median"] < kd["iae_median"]:
                where.append(f"lower IAE from {name} ({d['iae_median']:.2f} vs {kd['iae_median']:.2f} m·s)")
            r, kr = d["rmse_median"], kd["rmse_median"]
            if r is not None and kr is not None and r < kr:
                where.append(f"lower RMSE after settling from {name} ({r:.4f} vs {kr:.4f} m)")
        wins = wins_of(conds, f, ["kanayama"])
        if wins:
            where.append("settles more often under " + ", ".join(f"{c} ({_both(conds[c][f])})" for c in wins))
        return "; ".join(where) if where else "nowhere in these metrics"

    parts = [
        f"{f}: median settling {ratio(f, 'origin')} from {start_label(run, 'origin')} and {ratio(f, 'untrained')} "
        f"from {start_label(run, 'untrained')} "
        f"against Kanayama, settled {_both(s1[f], 'plant')} against "
        f"{_both(k, 'plant')}; better than Kanayama: {better(f)}"
        for f in fams
    ]
    return f"* **Learned controllers against Kanayama on the {run.cfg.plant.backend} plant.** " + ". ".join(parts) + "."


def _residual(run: Run) -> str:
    res = run.evaluate["residual"]
    w, wo = res["with_action"].get("gp"), res["without_action"].get("gp")
    return residual_finding(w, wo) if w and wo else ""


FINDINGS = (
    kanayama_vs_td3_1,
    model_based,
    training_dynamics,
    best_learned,
    learned_vs_kanayama,
    value_of_gp,
    _residual,
    classical_formation,
    generalisation,
    reachability,
    validation,
    robustness,
    hardest_formation,
    adaptation,
)
"""Every finding of the report, in order: ``(run) -> markdown bullet`` ("" where it does not apply)."""

_NUMBER = re.compile(r"[-+−]?\d[\d,.]*(?:\s*%)?")
_TITLE = re.compile(r"^\* \*\*(.+?)\*\*\s*")


def wording(text: str) -> str:
    """A finding with its numbers blanked: what it concludes (which is larger, which one, whether)."""
    return _NUMBER.sub("#", text)


def _reading(finding, run: Run) -> str:
    try:
        return wording(finding(run))
    except (KeyError, TypeError, ValueError, ZeroDivisionError, IndexError, jinja2.UndefinedError):
        return "error"


def with_stability(text: str, flip: float, seeds: str) -> str:
    """A finding bullet with the share of seed redraws that change its reading; above
    :data:`gptd3.report.runs.UNDECIDED_ABOVE` it is worded as undecided at ``seeds`` (what the finding rests on,
    e.g. "10 TD3_1 seeds"), not as a conclusion."""
    if flip <= UNDECIDED_ABOVE:
        return f"{text} *(Its reading holds in {1 - flip:.0%} of seed redraws.)*"
    m = _TITLE.match(text)
    title, rest = (m.group(1), text[m.end() :]) if m else ("This finding", text.removeprefix("* "))
    return (
        f"* **{title.rstrip('.')}: undecided at {seeds}.** Its reading changes in {flip:.0%} of seed "
        f"redraws, so what this run shows is not a conclusion: {rest}"
    )


def seeds_of(finding, run: Run) -> str:
    """The seeds ``finding`` compares, as the undecided wording names them: the default TD3_1's, unless it
    reads the variants, an ablation or the formation learners."""
    ab, n1 = run.cfg.evaluate.ablations, len(run.stage1["seeds"])
    special = {
        training_dynamics: lambda: f"{len(run.cfg.stage1.variant_seeds)} seeds per training dynamics",
        best_learned: lambda: f"{n1} TD3_1 and {len(run.cfg.stage1.variant_seeds)} residual and GP-mean TD3_1 seeds",
        value_of_gp: lambda: f"{n1} GP-trained and {len(ab.nominal_seeds)} nominal-model TD3_1 seeds",
        _residual: lambda: f"{len(ab.no_action_seeds)} paired TD3_2 seeds",
        classical_formation: lambda: f"{len(run.stage2['seeds'])} TD3_2 seeds",
        hardest_formation: lambda: f"{len(run.stage2['seeds'])} TD3_2 seeds",
    }
    return special[finding]() if finding in special else f"{n1} TD3_1 seeds"


def readings(run: Run, reps: list[Run] | None = None) -> dict[Callable[[Run], str], tuple[str, float | None]]:
    """Each finding the run has -> its bullet text and the share of seed redraws (``reps``: replicates of
    ``run``, default :func:`gptd3.report.runs.replicates`) on which its reading (:func:`wording`) changes."""
    reps = replicates(run) if reps is None else reps
    out = {}
    for finding in FINDINGS:
        text = finding(run)
        if text:
            out[finding] = (text, flip_probability(lambda r, f=finding: _reading(f, r), reps, wording(text)))
    return out


def findings(run: Run, reps: list[Run] | None = None) -> str:
    """Every finding bullet of the report, in order, each with its stability under a redraw of the seeds
    (:func:`readings`)."""
    return "\n".join(with_stability(text, flip, seeds_of(f, run)) for f, (text, flip) in readings(run, reps).items())


def _span(xs: list[float], spec: str = ".1f") -> str:
    lo, hi = min(xs), max(xs)
    return f"{lo:{spec}}" if f"{lo:{spec}}" == f"{hi:{spec}}" else f"{lo:{spec}}-{hi:{spec}}"


def _state_gp_motors(run: Run, motors: str, sg: dict) -> str:
    """The state-aware GP against the paper's on one motor model, in one sentence with its reading."""
    base, aware = list(sg["inputs"])
    per = sg["gp"][motors]
    pairs = [
        (per[base]["one_step"][r][o], per[aware]["one_step"][r][o])
        for r in per[base]["one_step"]
        for o in ("v", "omega")
    ]
    worse = sum(a["mse"] > b["mse_ci95"][1] for b, a in pairs)
    better = sum(a["mse"] < b["mse_ci95"][0] for b, a in pairs)
    ratio = [b["mse"] / a["mse"] for b, a in pairs]
    speed = {i: per[i]["top_speed_m_s"]["gp_over_true"] for i in (base, aware)}
    control = sg["control"][motors]

    def settled(i: str, fam: str) -> str:
        d = control[i][fam]
        grid = ", ".join(f"{g['settled_fraction']:.0%} of the feasible {p} grid" for p, g in d["grid"].items())
        starts = " / ".join(pct(d["starts"][s]["settled_fraction"]) for s in STARTS)
        medians = " / ".join(steps(d["starts"][s]["settling_step_median"]) for s in STARTS)
        return f"{starts} of runs from {starts_text(run)} (median {medians}) and {grid}"

    text = (
        f"With the {MOTOR_WORDS.get(motors, motors)}, the state-aware GP's one-step error is "
        f"{_span([a['mse_over_noise'] for _, a in pairs])}x the noise variance against "
        f"{_span([b['mse_over_noise'] for b, _ in pairs])}x for the paper's GP (the paper's over the state-aware: "
        f"{_span(ratio)}x); lower than the paper's GP's interval on {better} and higher on {worse} of "
        f"{len(pairs)} robot-outputs; its robot's top speed is {speed[aware]:.1%} of the true robot's (the "
        f"paper's GP {speed[base]:.1%}). GP-MPPI planning on it settles in {settled(aware, 'mppi')}; on the "
        f"paper's GP in {settled(base, 'mppi')}"
    )
    if "td3_1" in control[aware]:
        n = len(sg["td3_seeds"])
        text += (
            f". TD3_1 trained in it ({n} seeds, a table entry, not a conclusion) settles in "
            f"{settled(aware, 'td3_1')}; trained in the paper's GP in {settled(base, 'td3_1')}"
        )
    return text + "."


MOTOR_WORDS = {"webots": "paper's Webots motors", "torque_limited": "slow torque-limited motors"}


def state_gp_finding(run: Run) -> str:
    """Stage 07's finding: the state-aware GP against the paper's on each motor model ("" without its metrics).
    It compares models, and GP-MPPI on them (deterministic); the TD3_1 numbers rest on a few seeds and are
    stated as such, not concluded on."""
    sg = run.state_gp
    if not sg:
        return ""
    return "* **A GP that sees the robot's state.** " + " ".join(_state_gp_motors(run, m, sg) for m in sg["gp"])
