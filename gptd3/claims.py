"""The paper's claims as data: one record each, judged against the metrics of one run.

A :class:`Claim` names the paper's value, the metric it is compared with (a dotted path into the run's
metrics), its criterion (a function, its thresholds as named numbers), the seeds behind it, and how to
say what we measured and, when the claim does not hold, what the numbers show instead. Every sentence
is formatted from the metrics or the resolved configuration; nothing empirical is typed in.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from gptd3.adapt import recovery
from gptd3.config import Config
from gptd3.evaluation.metrics import settling_ci
from gptd3.evaluation.resample import flip_probability, replicate_fn


@dataclass(frozen=True)
class Run:
    """The metrics of one pipeline run and the configuration they were produced with."""

    data: dict
    gp: dict
    stage1: dict
    stage2: dict
    evaluate: dict
    adapt: dict
    cfg: Config

    def get(self, path: str) -> Any:
        """A value by dotted path, e.g. ``stage1.td3_1.origin.gp.settling_step_median``. A key may hold dots
        itself (``adapt.controllers.motor_one_0.7``): the shortest key that exists is taken at each level."""
        first, *rest = path.split(".")
        node: Any = getattr(self, first)
        i = 0
        while i < len(rest):
            for j in range(i + 1, len(rest) + 1):
                key = ".".join(rest[i:j])
                if isinstance(node, dict) and key in node:
                    node, i = node[key], j
                    break
            else:
                raise KeyError(f"{path}: no key {rest[i]!r}")
        return node

    def has(self, path: str) -> bool:
        try:
            self.get(path)
        except (KeyError, TypeError, AttributeError):
            return False
        return True


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (or one of ours, marked "(ours)") and how it is judged.

    Attributes:
        id: Stable identifier (tests and the README refer to it).
        claim: What is claimed, in a few words.
        paper: The paper's value, as the paper gives it.
        metric: Dotted path of our headline number in :class:`Run`.
        criterion: How we judge it, in words (may use ``{name}`` of ``thresholds``).
        thresholds: The numbers the criterion uses.
        values: ``(run) -> dict``: the numbers behind our reading.
        ours: ``(values, run) -> str``: our reading.
        held: ``(values, thresholds) -> bool | None`` (None: nothing to judge).
        seeds: ``(run) -> str``: the seeds and runs behind the numbers.
        why_not: ``(values, run, thresholds) -> str``: what the numbers show when the claim does not hold.
        requires: A metric path that must exist for the claim to be reported (e.g. an ablation).
        true_plant_only: Its numbers exist on the run's true plant only (nothing of it runs on the
            kinematic plant), so the kinematic column says so instead of "same".
    """

    id: str
    claim: str
    paper: str
    metric: str
    criterion: str
    values: Callable[[Run], dict]
    ours: Callable[[dict, Run], str]
    held: Callable[[dict, dict], bool | None]
    seeds: Callable[[Run], str]
    why_not: Callable[[dict, Run, dict], str] = lambda v, r, t: ""
    thresholds: dict = field(default_factory=dict)
    requires: str | None = None
    true_plant_only: bool = False

    def judge(self, run: Run) -> dict:
        """This claim's row of the claims table."""
        v = self.values(run)
        held = self.held(v, self.thresholds)
        return {
            "id": self.id,
            "claim": self.claim,
            "paper": self.paper,
            "metric": self.metric,
            "ours": self.ours(v, run),
            "criterion": self.criterion.format(**self.thresholds, tol_m=run.cfg.scenario.settle_tol_m),
            "held": held,
            "why_not": self.why_not(v, run, self.thresholds) if held is False else "",
            "seeds": self.seeds(run),
            "profile": run.stage1["profile"],
            "values": v,
        }


def judge_all(run: Run) -> list[dict]:
    """Every claim of :data:`CLAIMS` whose metrics exist in ``run``."""
    return [c.judge(run) for c in CLAIMS if c.requires is None or run.has(c.requires)]


REPLICATES = 100
"""Bootstrap redraws of the seeds behind every flip probability (a resolution of 1 %)."""
UNDECIDED_ABOVE = 0.10
"""A verdict or finding whose reading flips in more than this share of seed redraws is undecided."""


def replicates(run: Run, n: int = REPLICATES, seed: int = 0) -> list[Run]:
    """``n`` bootstrap replicates of ``run`` over its seeds (:func:`gptd3.evaluation.resample.resample_metrics`),
    seeded so that the report renders the same every time."""
    rng = np.random.default_rng(seed)
    draw = {k: replicate_fn(getattr(run, k)) for k in STAGE_METRICS}
    return [Run(**{k: draw[k](rng) for k in STAGE_METRICS}, cfg=run.cfg) for _ in range(n)]


def _held_on(claim: Claim, run: Run) -> bool | None | str:
    """The claim's verdict on one replicate (``"error"`` where its numbers cannot be read there)."""
    try:
        return claim.held(claim.values(run), claim.thresholds)
    except (KeyError, TypeError, ValueError, ZeroDivisionError):
        return "error"


def flips(run: Run, reps: list[Run]) -> dict[str, float | None]:
    """Claim id -> the share of seed redraws on which its verdict differs from the run's."""
    out = {}
    for c in CLAIMS:
        if c.requires is None or run.has(c.requires):
            out[c.id] = flip_probability(lambda r, c=c: _held_on(c, r), reps, _held_on(c, run))
    return out


def _stability(row: dict, flip: float | None) -> dict:
    row["flip_probability"] = flip
    row["decided"] = flip is None or flip <= UNDECIDED_ABOVE
    return row


STAGE_METRICS = ("data", "gp", "stage1", "stage2", "evaluate", "adapt")
"""The metrics files of the stages a :class:`Run` holds (``reports/metrics/<name>.json``)."""

ALT_PLANT = "kinematic"
"""The second true plant every claim is also judged on when the run's true plant is the physics."""


def _swap(node: Any, backend: str) -> Any:
    """A copy of a metrics tree where every mapping holding both ``plant`` and ``backend`` has the
    ``backend`` entry as its ``plant``."""
    if isinstance(node, dict):
        out = {k: _swap(v, backend) for k, v in node.items()}
        if "plant" in out and backend in out:
            out["plant"] = out[backend]
        return out
    if isinstance(node, list):
        return [_swap(v, backend) for v in node]
    return node


def on_plant(run: Run, backend: str = ALT_PLANT) -> Run:
    """The same run read as if ``backend`` had been its true plant: every claim that reads a true-plant
    metric then reads that backend's (the GP models, data and training are the same)."""
    swapped = {k: _swap(getattr(run, k), backend) for k in STAGE_METRICS}
    return Run(**swapped, cfg=run.cfg)


def judge_both(run: Run, reps: list[Run] | None = None) -> list[dict]:
    """:func:`judge_all` on the run's true plant, each row with a ``kinematic`` entry: the verdict and
    reading on the kinematic plant and whether the claim reads any plant metric at all (``same``: it
    does not). When the run's true plant is itself kinematic the entry is None."""
    reps = replicates(run) if reps is None else reps
    rows = judge_all(run)
    flip = flips(run, reps)
    has_alt = ALT_PLANT in run.stage1["td3_1"]["origin"]
    alt = {c["id"]: c for c in judge_all(on_plant(run))} if has_alt else {}
    alt_flip = flips(on_plant(run), replicates(on_plant(run))) if has_alt else {}
    only = {c.id for c in CLAIMS if c.true_plant_only}
    for r in rows:
        _stability(r, flip[r["id"]])
        a = alt.get(r["id"])
        r[ALT_PLANT] = a and _stability(
            {"held": a["held"], "ours": a["ours"], "same": a["values"] == r["values"]}, alt_flip.get(r["id"])
        )
        if a and r["id"] in only:
            r[ALT_PLANT] = {"held": None, "ours": f"not evaluated on the {ALT_PLANT} plant", "same": False}
    return rows


# --------------------------------------------------------------------------------------------------
# Formatting
# --------------------------------------------------------------------------------------------------


def fmt(x: Any, nd: int = 0) -> str:
    """A number as the report prints it (``never`` for a missing settling step)."""
    if x is None:
        return "never"
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    if isinstance(x, (int, float)):
        return f"{x:.{nd}f}"
    return str(x)


def steps(x: Any) -> str:
    """A settling step with its unit, or ``never``."""
    return "never" if x is None else f"{x:.0f} steps"


def lower(pct: float) -> str:
    """A reduction in percent as words: ``8.1 % lower`` or ``2.0 % higher``."""
    return f"{abs(pct):.1f} % {'lower' if pct >= 0 else 'higher'}"


def pct(x: float) -> str:
    return f"{x:.0%}"


def _ci(ci: list) -> str:
    return f"{fmt(ci[0])}–{fmt(ci[1])}"


def _n1(run: Run) -> str:
    return f"{len(run.stage1['seeds'])} TD3_1 seeds"


def _paired(run: Run) -> str:
    return f"{len(run.stage2['seeds'])} TD3_2 seeds, paired"


def _deterministic(run: Run) -> str:
    return "deterministic (1 run)"


def _dwell(run: Run) -> str:
    sc = run.cfg.scenario
    return f"inside {sc.settle_tol_m:g} m for the last ≥ {sc.settle_dwell_s:g} s"


# --------------------------------------------------------------------------------------------------
# The claims
# --------------------------------------------------------------------------------------------------


def _gp_values(run: Run) -> dict:
    per = run.gp["per_robot"]
    ratio = {o: {n: r[f"mse_{o}"] / r[f"noise_var_{o}"] for n, r in per.items()} for o in ("v", "omega")}
    worst = {o: max(ratio[o], key=ratio[o].get) for o in ratio}
    return {
        "mse_v": run.gp["mse_v"],
        "mse_omega": run.gp["mse_omega"],
        "worst_ratio_v": ratio["v"][worst["v"]],
        "worst_ratio_omega": ratio["omega"][worst["omega"]],
        "worst_robot_v": worst["v"],
        "worst_robot_omega": worst["omega"],
        **{
            f"{k}_ratio_{o}": run.gp[f"{k}_{o}"] / run.gp[f"noise_var_{o}"]
            for k in ("mse_steady", "history_ms")
            for o in ("v", "omega")
            if f"{k}_{o}" in run.gp
        },
    }


def _gp_why(v: dict, run: Run, t: dict) -> str:
    text = (
        f"Worst robots: {v['worst_robot_v']} (v, {v['worst_ratio_v']:.2f} × the noise "
        f"variance) and {v['worst_robot_omega']} (ω, {v['worst_ratio_omega']:.2f} ×)."
    )
    if "history_ms_ratio_v" not in v:
        return text
    return text + (
        f" On the {run.cfg.plant.backend} plant a measured (v, ω) also depends on the command before: the held-out "
        f"truths differ from each command's steady response by a mean square of {v['history_ms_ratio_v']:.1f} × "
        f"(v) and {v['history_ms_ratio_omega']:.1f} × (ω) the noise variance (averaged over robots), which no map "
        f"of (u_l, u_r) alone can predict. Against the steady responses the GP's MSE is "
        f"{v['mse_steady_ratio_v']:.1f} × (v) and {v['mse_steady_ratio_omega']:.1f} × (ω) the noise variance."
    )


def _settling(run: Run, fam: str, start: str, backend: str = "gp") -> dict:
    d = run.stage1[fam][start][backend]
    return {
        "median": d["settling_step_median"],
        "settled": d["settled_fraction"],
        "ci95": settling_ci(d["settling_steps"], run.cfg.scenario.episode_steps),
        "n_runs": len(d["settling_steps"]),
        "n_settled": sum(s is not None for s in d["settling_steps"]),
        "final_error": d["final_error_median"],
        "iae": d["iae_median"],
    }


PAPER_CONFIGURATION = "td3_1_mean"
"""The paper's literal TD3_1 (trained in the GP posterior means): its numbers are shown beside every
claim judged on the default TD3_1, which the validation set chose."""


def _td3_1_at(run: Run, start: str) -> dict:
    paper = PAPER_CONFIGURATION in run.stage1["families"]
    return {
        **_settling(run, "td3_1", start),
        "bound": run.stage1["bound_steps"][start],
        "bound_action_range": run.stage1["bound_steps_action_range"][start],
        "paper_configuration": _settling(run, PAPER_CONFIGURATION, start) if paper else None,
    }


def _td3_1_origin(run: Run) -> dict:
    return _td3_1_at(run, "origin")


def _paper_configuration(v: dict) -> str:
    """The paper's literal configuration beside the default TD3_1's number ("" when it did not run)."""
    p = v.get("paper_configuration")
    if not p:
        return ""
    return (
        f"; the paper's configuration ({PAPER_CONFIGURATION}, {p['n_runs']} seeds): {steps(p['median'])}, "
        f"{pct(p['settled'])} settled"
    )


def _why_settle(paper_steps: int):
    """What the numbers show when a settling claim fails: unsettled seeds, the physical bound, the median."""

    def why(v: dict, run: Run, t: dict) -> str:
        parts = []
        if v["n_settled"] < v["n_runs"]:
            parts.append(f"{v['n_runs'] - v['n_settled']} of {v['n_runs']} seeds do not settle ({_dwell(run)}).")
        bound = v["bound_action_range"]
        if paper_steps < bound:
            r = run.cfg.robot
            v_a = r.wheel_radius_m * run.cfg.stage1.action_range
            parts.append(
                f"The paper's {paper_steps} steps is below the physical bound of {bound} steps at TD3_1's own "
                f"action range (top speed {v_a:.2f} m/s; {v['bound']} steps even at the wheel limit, "
                f"{r.v_max_m_s:.3f} m/s): no controller with these limits is within reach of the target earlier, "
                "so the paper's convergence criterion must be looser than ours."
            )
        if v["median"] is not None and v["median"] > t["max_steps"]:
            parts.append(f"Our median of {v['median']:.0f} steps is above the {t['max_steps']}-step threshold.")
        return " ".join(parts)

    return why


def _pid_origin(run: Run) -> dict:
    pid, t = _settling(run, "pid", "origin"), _settling(run, "td3_1", "origin")
    red = None if pid["median"] is None or t["median"] is None else 100 * (1 - t["median"] / pid["median"])
    return {
        "pid": pid["median"],
        "td3_1": t["median"],
        "reduction_pct": red,
        "pid_final_error": pid["final_error"],
        "pid_iae": pid["iae"],
        "td3_1_iae": t["iae"],
    }


def _pid_origin_ours(v: dict, run: Run) -> str:
    horizon = run.cfg.scenario.episode_steps
    if v["pid"] is None and v["td3_1"] is not None:
        return f"PID never settles in {horizon} steps: reduction > {100 * (1 - v['td3_1'] / horizon):.0f} %"
    if v["pid"] is None:
        return f"neither PID nor TD3_1 settles in {horizon} steps"
    red = f", reduction {v['reduction_pct']:.0f} %" if v["reduction_pct"] is not None else ""
    return f"PID {steps(v['pid'])}, TD3_1 {steps(v['td3_1'])}{red}"


def _pid_origin_why(v: dict, run: Run, t: dict) -> str:
    sc = run.cfg.scenario
    if v["pid"] is None:
        path = run.cfg.scenario.paths[sc.path]
        speed = 2 * math.pi * path.radius_m / path.period_s if path.kind == "circle" else path.speed_m_s
        return (
            f"With the paper's gains PID ends the episode {v['pid_final_error']:.3f} m from the target (tolerance "
            f"{sc.settle_tol_m:g} m), with an integrated error of {v['pid_iae']:.2f} m·s against TD3_1's "
            f"{v['td3_1_iae']:.2f} m·s; following the path alone takes {speed / run.cfg.robot.wheel_radius_m:.0f} "
            "rad/s of wheel speed."
        )
    return f"PID settles at {v['pid']:.0f} steps; TD3_1 needs {v['reduction_pct']:.0f} % fewer."


def _gptd3_values(run: Run) -> dict:
    imp = run.stage2["improvement"]["gp"]
    return {
        "median": imp["total_reward_delta_median"],
        "ci95": imp["total_reward_delta_ci95"],
        "k960_median": imp["reward_k960_gain_pct_median"],
        "k960_ci95": imp["reward_k960_gain_pct_ci95"],
        "e_c_k960_reduction_pct_median": imp["e_c_k960_reduction_pct_median"],
        "e_c_reduction_pct_median": imp["e_c_reduction_pct_median"],
        "final_e_d_gptd3": run.stage2["gptd3"]["gp"]["final_e_d"],
        "final_e_d_td3_1": run.stage2["td3_1"]["gp"]["final_e_d"],
    }


def _gptd3_reward_why(v: dict, run: Run, t: dict) -> str:
    s2 = run.cfg.stage2
    return (
        f"The stage-2 reward is a sum of potential changes, so an episode's total is k_d2 (e_d(0) − e_d(K)) + "
        f"k_c (e_c(0) − e_c(K)) with k_d2 = {s2.k_d2:g}, k_c = {s2.k_c:g}: it depends only on the first and last "
        f"errors. Both start from the same poses and end {v['final_e_d_gptd3']:.3f} m (GPTD3) and "
        f"{v['final_e_d_td3_1']:.3f} m (TD3_1 alone) from their slots, which bounds the gain."
    )


def _joint_values(run: Run) -> dict:
    g, dd, tt = (run.stage2[m]["gp"] for m in ("gptd3", "ddpg", "td3"))
    return {
        "ddpg_final_e_d": dd["final_e_d"],
        "td3_final_e_d": tt["final_e_d"],
        "gptd3_final_e_d": g["final_e_d"],
        "ddpg_reward": dd["total_reward_median"],
        "td3_reward": tt["total_reward_median"],
        "gptd3_reward": g["total_reward_median"],
        "tol_m": run.cfg.scenario.settle_tol_m,
    }


def _joint_held(v: dict, t: dict) -> bool:
    tol = v["tol_m"]
    return bool(
        v["ddpg_final_e_d"] > tol
        and v["td3_final_e_d"] > tol
        and v["gptd3_final_e_d"] <= tol
        and v["gptd3_reward"] > max(v["ddpg_reward"], v["td3_reward"])
    )


def _joint_why(v: dict, run: Run, t: dict) -> str:
    tol = run.cfg.scenario.settle_tol_m
    within = [m.upper() for m in ("ddpg", "td3") if v[f"{m}_final_e_d"] <= tol]
    best = max(("ddpg", "td3", "gptd3"), key=lambda m: v[f"{m}_reward"])
    parts = []
    if within:
        parts.append(
            f"{' and '.join(within)} trained from scratch end{'s' if len(within) == 1 else ''} within "
            f"{tol:g} m of the slots."
        )
    if best != "gptd3":
        parts.append(
            f"{best.upper()} earns the most reward ({v[f'{best}_reward']:.1f} against GPTD3's {v['gptd3_reward']:.1f})."
        )
    parts.append(
        "Here the four followers share one policy and one replay buffer (four transitions per step), "
        "as TD3_2 does; the paper does not say how its DDPG/TD3 baselines observed the other agents or "
        "shared parameters."
    )
    return " ".join(parts)


def _literal_values(run: Run) -> dict:
    lit = run.evaluate["stage1_ablations"]["td3_1_literal"]
    t = run.stage1["td3_1"]
    return {
        "literal_origin": lit["origin"]["gp"]["settled_fraction"],
        "literal_untrained": lit["untrained"]["gp"]["settled_fraction"],
        "literal_final_error": lit["origin"]["gp"]["final_error_median"],
        "default_origin": t["origin"]["gp"]["settled_fraction"],
        "default_untrained": t["untrained"]["gp"]["settled_fraction"],
    }


def _literal_why(v: dict, run: Run, t: dict) -> str:
    p = run.cfg.stage1.reward.p_threshold_m
    where = "outside" if v["literal_final_error"] > p else "inside"
    return (
        f"The literal reading pays +r1 and k_p·(Δp_follower − Δp_target) every step outside the {p:g} m "
        "threshold and only potential changes plus a non-positive heading term inside it; the trained policies "
        f"end a median {v['literal_final_error']:.2f} m from the target, {where} the threshold."
    )


def _plant_values(run: Run, fam: str = "td3_1") -> dict:
    o, u = (run.stage1[fam][s]["plant"] for s in ("origin", "untrained"))
    k = (run.stage1["kanayama"][s]["plant"] for s in ("origin", "untrained"))
    return {
        "kanayama_median_origin": next(k)["settling_step_median"],
        "kanayama_median_untrained": next(k)["settling_step_median"],
        "origin": o["settled_fraction"],
        "untrained": u["settled_fraction"],
        "median_origin": o["settling_step_median"],
        "median_untrained": u["settling_step_median"],
    }


def _plant_settling(claim_id: str, fam: str, text: str, seeds: Callable[[Run], str]) -> Claim:
    """A claim of ours: controller family ``fam`` settles on the true plant from both test starts."""
    label = {"td3_1": "TD3_1", "mppi": "GP-MPPI"}.get(fam, fam)
    return Claim(
        id=claim_id,
        claim=text,
        paper="not tested",
        metric=f"stage1.{fam}.origin.plant.settled_fraction",
        values=lambda r: _plant_values(r, fam),
        requires=f"stage1.{fam}",
        ours=lambda v, r: (
            f"settles in {pct(v['origin'])} (origin) and {pct(v['untrained'])} (untrained) of runs; "
            f"median {fmt(v['median_origin'])} / {fmt(v['median_untrained'])} steps (Kanayama "
            f"{fmt(v['kanayama_median_origin'])} / {fmt(v['kanayama_median_untrained'])})"
        ),
        criterion="≥ {min_fraction:.0%} of runs settle from both starts",
        thresholds={"min_fraction": 0.8},
        held=lambda v, t: bool(v["origin"] >= t["min_fraction"] and v["untrained"] >= t["min_fraction"]),
        seeds=seeds,
        why_not=lambda v, r, t: (
            f"On the plant {label} settles in {pct(v['origin'])} / {pct(v['untrained'])} of runs ({_dwell(r)})."
        ),
    )


ADAPT_CHANGE = "motor_one_0.7"
"""The changed robot the adaptation claim is judged on (one motor at 70 % strength)."""


def _adapt_values(run: Run) -> dict:
    r = recovery(run.adapt, ADAPT_CHANGE)
    shown = r["first"] or r["best"]
    return {
        "met": r["first"] is not None,
        "n": shown["n"],
        "m": shown["m"],
        "origin": shown["settled"]["origin"],
        "untrained": shown["settled"]["untrained"],
        "rel_origin": shown["median_over_unchanged"]["origin"],
        "rel_untrained": shown["median_over_unchanged"]["untrained"],
        "before_origin": r["unadapted"]["origin"],
        "before_untrained": r["unadapted"]["untrained"],
    }


def _ratio(x: float | None) -> str:
    return "never" if x is None else f"{x:.2f}x"


def _gptd3_plant_values(run: Run) -> dict:
    ip = run.stage2["improvement"]["plant"]
    return {
        "median": ip["e_c_reduction_pct_median"],
        "ci95": ip["e_c_reduction_pct_ci95"],
        "reward_delta": ip["total_reward_delta_median"],
    }


CLAIMS: list[Claim] = [
    Claim(
        id="gp_mse",
        claim="GP fit MSE (Table 3)",
        paper="v 0.00168, ω 0.00197 (units not stated)",
        metric="gp.mse_v",
        values=_gp_values,
        ours=lambda v, r: (
            f"v {v['mse_v']:.2e} (m/s)², ω {v['mse_omega']:.2e} (rad/s)²; MSE / noise variance ≤ "
            f"{v['worst_ratio_v']:.2f} (v), {v['worst_ratio_omega']:.2f} (ω) on every robot"
        ),
        criterion="GP error below the sensor-noise variance on every robot (the paper's point: the GP filters noise)",
        thresholds={"max_ratio": 1.0},
        held=lambda v, t: bool(v["worst_ratio_v"] < t["max_ratio"] and v["worst_ratio_omega"] < t["max_ratio"]),
        seeds=lambda r: f"{len(r.gp['per_robot'])} robots, 1 fit each",
        why_not=_gp_why,
    ),
    Claim(
        id="td3_1_origin",
        claim="TD3_1 settles from the trained start (0, 0)",
        paper="350 steps",
        metric="stage1.td3_1.origin.gp.settling_step_median",
        values=_td3_1_origin,
        ours=lambda v, r: (
            f"{steps(v['median'])} (95% CI {_ci(v['ci95'])}), {pct(v['settled'])} of seeds; physical "
            f"bound {v['bound_action_range']} at the ±{r.cfg.stage1.action_range:g} action range "
            f"({v['bound']} at the wheel limit)" + _paper_configuration(v)
        ),
        criterion="every seed settles, median ≤ {max_steps} (2 × the paper's 350)",
        thresholds={"max_steps": 700},
        held=lambda v, t: bool(v["settled"] == 1 and v["median"] is not None and v["median"] <= t["max_steps"]),
        seeds=_n1,
        why_not=_why_settle(350),
    ),
    Claim(
        id="pid_origin",
        claim="PID (paper gains) settles from (0, 0); TD3_1 75 % faster",
        paper="1500 steps (TD3_1 75 % fewer)",
        metric="stage1.pid.origin.gp.settling_step_median",
        values=_pid_origin,
        ours=_pid_origin_ours,
        criterion="PID settles within {max_steps} steps (2 × 1500) and TD3_1 needs ≥ {min_reduction_pct} % fewer",
        thresholds={"max_steps": 3000, "min_reduction_pct": 75},
        held=lambda v, t: bool(
            v["pid"] is not None
            and v["pid"] <= t["max_steps"]
            and v["reduction_pct"] is not None
            and v["reduction_pct"] >= t["min_reduction_pct"]
        ),
        seeds=_deterministic,
        why_not=_pid_origin_why,
    ),
    Claim(
        id="td3_1_untrained",
        claim="TD3_1 from the untrained start (2.2, 0.1)",
        paper="750 steps",
        metric="stage1.td3_1.untrained.gp.settling_step_median",
        values=lambda r: _td3_1_at(r, "untrained"),
        ours=lambda v, r: (
            f"{steps(v['median'])} (95% CI {_ci(v['ci95'])}), {pct(v['settled'])} of seeds" + _paper_configuration(v)
        ),
        criterion="every seed settles, median ≤ {max_steps}",
        thresholds={"max_steps": 1000},
        held=lambda v, t: bool(v["settled"] == 1 and v["median"] is not None and v["median"] <= t["max_steps"]),
        seeds=_n1,
        why_not=_why_settle(750),
    ),
    Claim(
        id="pid_untrained",
        claim="PID fails from the untrained start",
        paper="fails",
        metric="stage1.pid.untrained.gp.settling_step_median",
        values=lambda r: {"pid": r.stage1["pid"]["untrained"]["gp"]["settling_step_median"]},
        ours=lambda v, r: "fails (never settles)" if v["pid"] is None else f"settles at {fmt(v['pid'])}",
        criterion="PID never settles",
        held=lambda v, t: v["pid"] is None,
        seeds=_deterministic,
        why_not=lambda v, r, t: f"PID settles at {v['pid']:.0f} steps from the untrained start in our setting.",
    ),
    Claim(
        id="kanayama",
        claim="(ours) Kanayama tracking law, same limits",
        paper="not in the paper",
        metric="stage1.kanayama.origin.gp.settling_step_median",
        values=lambda r: {s: r.stage1["kanayama"][s]["gp"]["settling_step_median"] for s in ("origin", "untrained")},
        ours=lambda v, r: f"settles at {fmt(v['origin'])} from (0, 0) and {fmt(v['untrained'])} from (2.2, 0.1)",
        criterion="—",
        held=lambda v, t: None,
        seeds=_deterministic,
    ),
    Claim(
        id="gptd3_reward",
        claim="TD3_1 + TD3_2 over TD3_1 alone, 4 followers: total reward",
        paper="+20.93",
        metric="stage2.improvement.gp.total_reward_delta_median",
        values=_gptd3_values,
        ours=lambda v, r: f"{v['median']:+.2f} (95% CI {v['ci95'][0]:+.2f} to {v['ci95'][1]:+.2f})",
        criterion="the gain's 95% CI is above 0 (its size depends on the reward's units)",
        held=lambda v, t: bool(v["ci95"][0] > 0),
        seeds=_paired,
        why_not=_gptd3_reward_why,
    ),
    Claim(
        id="gptd3_k960",
        claim="TD3_1 + TD3_2: reward before k = 960",
        paper="+7 %",
        metric="stage2.improvement.gp.reward_k960_gain_pct_median",
        values=_gptd3_values,
        ours=lambda v, r: (
            f"{v['k960_median']:+.1f} % (95% CI {v['k960_ci95'][0]:+.1f} to {v['k960_ci95'][1]:+.1f} %);"
            f" e_c {lower(v['e_c_k960_reduction_pct_median'])} before k = 960, "
            f"{lower(v['e_c_reduction_pct_median'])} over the episode"
        ),
        criterion="median gain ≥ {min_gain_pct} % and its 95% CI above 0",
        thresholds={"min_gain_pct": 7},
        held=lambda v, t: bool(v["k960_median"] >= t["min_gain_pct"] and v["k960_ci95"][0] > 0),
        seeds=_paired,
        why_not=lambda v, r, t: (
            f"TD3_2's correction is at most ±{r.cfg.stage2.action_range:g} rad/s on top of TD3_1's "
            f"±{r.cfg.stage1.action_range:g}; the measured gain before k = 960 is "
            f"{v['k960_median']:+.1f} % (95% CI {v['k960_ci95'][0]:+.1f} to "
            f"{v['k960_ci95'][1]:+.1f} %)."
        ),
    ),
    Claim(
        id="joint_training",
        claim="DDPG and TD3 trained directly on the multi-agent task",
        paper="do not converge (Fig. 5); GPTD3 does",
        metric="stage2.td3.gp.final_e_d",
        values=_joint_values,
        ours=lambda v, r: (
            f"final slot error: DDPG {v['ddpg_final_e_d']:.3f} m, TD3 {v['td3_final_e_d']:.3f} m, GPTD3 "
            f"{v['gptd3_final_e_d']:.3f} m; total reward {v['ddpg_reward']:.1f} / {v['td3_reward']:.1f} "
            f"/ {v['gptd3_reward']:.1f}"
        ),
        criterion="DDPG and TD3 end > {tol_m:g} m from the slots, GPTD3 within, and GPTD3 earns the most reward",
        held=_joint_held,
        seeds=lambda r: f"{len(r.stage2['baseline_seeds'])} seeds each, GPTD3 {len(r.stage2['seeds'])}",
        why_not=_joint_why,
    ),
    Claim(
        id="reward_literal",
        claim="The dual-layer reward (eqs. 14-20) trains TD3_1",
        paper="yes (it is the paper's reward)",
        metric="evaluate.stage1_ablations.td3_1_literal.origin.gp.settled_fraction",
        values=_literal_values,
        requires="evaluate.stage1_ablations.td3_1_literal",
        ours=lambda v, r: (
            f"literal reading: {pct(v['literal_origin'])} / {pct(v['literal_untrained'])} of seeds settle "
            f"(final error {v['literal_final_error']:.2f} m); with our added dense term: "
            f"{pct(v['default_origin'])} / {pct(v['default_untrained'])}"
        ),
        criterion="the literal reading settles from both starts in every seed",
        held=lambda v, t: bool(v["literal_origin"] == 1 and v["literal_untrained"] == 1),
        seeds=lambda r: (
            f"{len(r.evaluate['seeds']['ablations']['literal_seeds'])} literal seeds, {len(r.stage1['seeds'])} default"
        ),
        why_not=_literal_why,
    ),
    _plant_settling(
        "td3_1_plant",
        "td3_1",
        "(ours) TD3_1 on the true plant with 3 % sensor noise",
        lambda r: f"{len(r.stage1['seeds'])} seeds × {r.cfg.stage1.eval_plant_episodes} noise runs",
    ),
    _plant_settling(
        "mppi_plant",
        "mppi",
        "(ours) GP-MPPI (MPC on the same GP models) on the true plant",
        lambda r: f"1 planner (seeded) × {r.cfg.stage1.eval_plant_episodes} noise runs",
    ),
    Claim(
        id="adapt_motor",
        claim="(ours) After one motor weakens to 70 %, a little new data brings TD3_1 back",
        paper="not tested",
        metric=f"adapt.controllers.{ADAPT_CHANGE}",
        values=_adapt_values,
        requires=f"adapt.controllers.{ADAPT_CHANGE}",
        true_plant_only=True,
        ours=lambda v, r: (
            f"{'first met' if v['met'] else 'best'} at N = {v['n']} samples, M = {v['m']} steps: settles in "
            f"{pct(v['origin'])} / {pct(v['untrained'])} of runs (un-adapted {pct(v['before_origin'])} / "
            f"{pct(v['before_untrained'])}), median {_ratio(v['rel_origin'])} / {_ratio(v['rel_untrained'])} "
            "of the unchanged robot's"
        ),
        criterion="with N <= 100 new samples and M <= 5000 steps: >= 95 % settled from both starts, medians "
        "within 1.2x of the unchanged robot's",
        held=lambda v, t: bool(v["met"]),
        seeds=lambda r: f"{len(r.adapt['seeds'])} seeds × {r.adapt['eval_episodes']} noise run(s)",
        why_not=lambda v, r, t: (
            f"The best budget within N <= 100, M <= 5000 (N = {v['n']}, M = {v['m']}) settles in "
            f"{pct(v['origin'])} / {pct(v['untrained'])} of runs, medians {_ratio(v['rel_origin'])} / "
            f"{_ratio(v['rel_untrained'])} of the unchanged robot's."
        ),
    ),
    Claim(
        id="gptd3_plant",
        claim="(ours) TD3_2's compensation on the true plant",
        paper="not tested",
        metric="stage2.improvement.plant.e_c_reduction_pct_median",
        values=_gptd3_plant_values,
        requires="stage2.improvement.plant",
        ours=lambda v, r: (
            f"e_c {lower(v['median'])} (95% CI of the reduction {v['ci95'][0]:+.1f} to "
            f"{v['ci95'][1]:+.1f} %); total reward {v['reward_delta']:+.2f}"
        ),
        criterion="the e_c reduction's 95% CI is above 0",
        held=lambda v, t: bool(v["ci95"][0] > 0),
        seeds=lambda r: f"{len(r.stage2['seeds'])} seeds × {r.cfg.stage2.eval_plant_episodes} noise runs, paired",
        why_not=lambda v, r, t: (
            f"On the plant the e_c reduction is {v['median']:+.1f} % with a 95% CI of "
            f"{v['ci95'][0]:+.1f} to {v['ci95'][1]:+.1f} %."
        ),
    ),
]
"""Every claim of the paper we compare with, and ours, in report order."""

PAPER_CLAIMS = (
    "gp_mse",
    "td3_1_origin",
    "pid_origin",
    "td3_1_untrained",
    "pid_untrained",
    "gptd3_reward",
    "gptd3_k960",
    "joint_training",
    "reward_literal",
)
"""The ids of the paper's own claims (every committed run must report each)."""
