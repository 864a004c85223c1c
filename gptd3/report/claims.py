"""The paper's claims as data: one row each, judged against the metrics of one run.

The claims table is ``reports/templates/claims.yaml``; each row becomes a :class:`Claim` of :data:`CLAIMS`:
the paper's value, the metric it is compared with (a dotted path into the run's metrics), the numbers
behind our reading (metric paths or a function of :data:`VALUES`), its criterion (a name in
:data:`CRITERIA`) and ``t``, the paper's numbers and our thresholds. What the table says of it (the claim
in words, our reading, the criterion, what the numbers show when it does not hold, the seeds) is written
in ``reports/templates/claims.md.j2``, from those values and what :data:`SHOWN` computes beside them (the
templates do no arithmetic); nothing empirical is typed in. How firmly the run supports each verdict is the
share of seed redraws that flip it (:func:`flips`, over the replicates of :mod:`gptd3.report.runs`), and
whether it replicates is its verdict on each of the run's two seed sets (:func:`judge_both`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import yaml

from gptd3.evaluation.adapt import MAX_M, MAX_N, RATIO, SETTLED, recovery
from gptd3.evaluation.metrics import settling_ci
from gptd3.evaluation.resample import flip_probability
from gptd3.report.environment import TEMPLATES, macros
from gptd3.report.runs import ALT_PLANT, Run, decided, on_plant, replicates, seed_sets, seeds_to_decide

PAPER_CONFIGURATION = "td3_1_mean"
"""The paper's literal TD3_1 (trained in the GP posterior means): its numbers are shown beside every
claim judged on the default TD3_1, which the validation set chose."""


def path_speed(path: Any) -> float:
    """A leader path's speed (m/s): a circle's circumference over its period, else its ``speed_m_s``."""
    return 2 * math.pi * path.radius_m / path.period_s if path.kind == "circle" else path.speed_m_s


# --------------------------------------------------------------------------------------------------
# A claim and how it is judged
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Claim:
    """One claim of the paper (or one of ours, marked "(ours)") and how it is judged.

    Attributes:
        id: Stable identifier (tests and the README refer to it); its sentences are the macros
            ``<id>_claim``, ``_ours``, ``_criterion``, ``_why_not`` and ``_seeds`` of ``claims.md.j2``.
        paper: The paper's value, as the paper gives it (may use ``{name}`` of ``t``).
        metric: Dotted path of our headline number in :class:`Run`.
        values: ``(run, t) -> dict``: the numbers behind our reading.
        criterion: The name of its criterion in :data:`CRITERIA`.
        t: The paper's numbers and our thresholds, named (the criterion and the sentences read them).
        shared: Prefixes of macros it shares with other claims, where it has no ``<id>_`` macro of a part.
        requires: A metric path that must exist for the claim to be reported (e.g. an ablation).
        true_plant_only: Its numbers exist on the run's true plant only (nothing of it runs on the
            kinematic plant), so the kinematic column says so instead of "same".
    """

    id: str
    paper: str
    metric: str
    values: Callable[[Run, dict], dict]
    criterion: str
    t: dict = field(default_factory=dict)
    shared: tuple[str, ...] = ()
    requires: str | None = None
    true_plant_only: bool = False

    def shown(self, run: Run, v: dict) -> dict:
        """``v`` with what its sentences show beyond it (:data:`SHOWN` of its id and shared prefixes)."""
        out = dict(v)
        for name in (self.id, *self.shared):
            if name in SHOWN:
                out.update(SHOWN[name](run, v, self.t))
        return out

    def say(self, part: str, v: dict, run: Run) -> str:
        """One sentence of this claim's row (``part``: claim, ours, criterion, why_not or seeds), ``v`` its
        values with what :meth:`shown` adds."""
        for name in (f"{p}_{part}" for p in (self.id, *self.shared)):
            if hasattr(macros("claims.md.j2"), name):
                return getattr(macros("claims.md.j2"), name)(v, run, self.t)
        raise KeyError(f"claims.md.j2 has no {part} for {self.id}")

    def judge(self, run: Run) -> dict:
        """This claim's row of the claims table."""
        v = self.values(run, self.t)
        held = CRITERIA[self.criterion](v, self.t)
        w = self.shown(run, v)
        return {
            "id": self.id,
            "claim": self.say("claim", w, run),
            "paper": self.paper.format(**self.t),
            "metric": self.metric,
            "ours": self.say("ours", w, run),
            "criterion": self.say("criterion", w, run),
            "held": held,
            "why_not": self.say("why_not", w, run) if held is False else "",
            "seeds": self.say("seeds", w, run),
            "profile": run.stage1["profile"],
            "values": v,
        }

    def held_on(self, run: Run) -> bool | None | str:
        """The verdict on one replicate (``"error"`` where its numbers cannot be read there)."""
        try:
            return CRITERIA[self.criterion](self.values(run, self.t), self.t)
        except (KeyError, TypeError, ValueError, ZeroDivisionError):
            return "error"


def judge_all(run: Run) -> list[dict]:
    """Every claim of :data:`CLAIMS` whose metrics exist in ``run``."""
    return [c.judge(run) for c in CLAIMS if c.requires is None or run.has(c.requires)]


def flips(run: Run, reps: list[Run]) -> dict[str, float | None]:
    """Claim id -> the share of seed redraws on which its verdict differs from the run's."""
    judged = [c for c in CLAIMS if c.requires is None or run.has(c.requires)]
    return {c.id: flip_probability(c.held_on, reps, c.held_on(run)) for c in judged}


def _stability(row: dict, flip: float | None) -> dict:
    row["flip_probability"] = flip
    row["decided"] = decided(flip)
    row["to_decide"] = seeds_to_decide(flip)
    return row


def same_verdict(verdicts: dict[str, bool | None | str]) -> bool | None:
    """Whether a claim has the same verdict on each seed set (None: it judges nothing)."""
    vs = list(verdicts.values())
    return None if all(v is None for v in vs) else all(v == vs[0] for v in vs)


def judge_both(run: Run, reps: list[Run] | None = None, sets: dict[str, Run] | None = None) -> list[dict]:
    """:func:`judge_all` on the run's true plant, each row with a ``kinematic`` entry: the verdict and
    reading on the kinematic plant and whether the claim reads any plant metric at all (``same``: it
    does not). When the run's true plant is itself kinematic the entry is None. Each row also has its
    verdict on each seed set (``seed_sets``: :func:`gptd3.report.runs.seed_sets`) and ``same_on_sets``
    (:func:`same_verdict`)."""
    reps = replicates(run) if reps is None else reps
    sets = seed_sets(run) if sets is None else sets
    rows = judge_all(run)
    flip = flips(run, reps)
    by_id = {c.id: c for c in CLAIMS}
    for r in rows:
        r["seed_sets"] = {w: by_id[r["id"]].held_on(s) for w, s in sets.items()}
        r["same_on_sets"] = same_verdict(r["seed_sets"]) if r["held"] is not None else None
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
            r[ALT_PLANT] = {"held": None, "ours": macros("claims.md.j2").not_evaluated(ALT_PLANT), "same": False}
    return rows


def summary(claims: list[dict]) -> dict[str, int | float | None]:
    """What the claims say in a few numbers, for the headline (:mod:`gptd3.report.headline`): how many are held,
    not held (both decided), undecided (a judged verdict that flips in more than
    :data:`gptd3.report.runs.UNDECIDED_ABOVE` of the seed redraws) and not judged, and the GP's worst MSE over the
    noise variance (any robot, v or omega)."""
    judged = [c for c in claims if isinstance(c["held"], bool)]
    gp = next((c["values"] for c in claims if c["id"] == "gp_mse"), None)
    return {
        "held": sum(c["held"] and c["decided"] for c in judged),
        "not_held": sum(not c["held"] and c["decided"] for c in judged),
        "undecided": sum(not c["decided"] for c in judged),
        "not_judged": len(claims) - len(judged),
        "gp_worst_mse_over_noise": max(gp["worst_ratio_v"], gp["worst_ratio_omega"]) if gp else None,
    }


CRITERIA: dict[str, Callable[[dict, dict], bool | None]] = {
    "below the noise": lambda v, t: bool(
        v["worst_ratio_v"] < t["max_ratio"] and v["worst_ratio_omega"] < t["max_ratio"]
    ),
    "settles within": lambda v, t: bool(
        v["settled"] == 1 and v["median"] is not None and v["median"] <= t["max_steps"]
    ),
    "faster than PID": lambda v, t: bool(
        v["pid"] is not None
        and v["pid"] <= t["max_steps"]
        and v["reduction_pct"] is not None
        and v["reduction_pct"] >= t["min_reduction_pct"]
    ),
    "never settles": lambda v, t: v["pid"] is None,
    "not judged": lambda v, t: None,
    "CI above 0": lambda v, t: bool(v["ci95"][0] > 0),
    "gain at least": lambda v, t: bool(v["k960_median"] >= t["min_gain_pct"] and v["k960_ci95"][0] > 0),
    # DDPG and TD3 end outside the settling tolerance of their slots, GPTD3 inside, and with the most reward
    "only GPTD3 converges": lambda v, t: bool(
        v["ddpg_final_e_d"] > v["tol_m"]
        and v["td3_final_e_d"] > v["tol_m"]
        and v["gptd3_final_e_d"] <= v["tol_m"]
        and v["gptd3_reward"] > max(v["ddpg_reward"], v["td3_reward"])
    ),
    "literal settles": lambda v, t: bool(v["literal_origin"] == 1 and v["literal_untrained"] == 1),
    "settles often": lambda v, t: bool(v["origin"] >= t["min_fraction"] and v["untrained"] >= t["min_fraction"]),
    "recovered": lambda v, t: bool(v["met"]),
}
"""The criteria by name: ``(values, t) -> verdict`` (None: nothing to judge)."""


# --------------------------------------------------------------------------------------------------
# The numbers behind each reading: (run, t) -> values
# --------------------------------------------------------------------------------------------------


def _paths(paths: dict[str, str]) -> Callable[[Run, dict], dict]:
    """Values read from metric paths by name (formatted with the claim's ``t``)."""
    return lambda run, t: {name: run.get(p.format(**t)) for name, p in paths.items()}


def noise_ratios(gp: dict, key: str = "mse") -> dict[str, dict[str, float]]:
    """Per robot of ``gp.json``'s ``per_robot`` and output (``v``, ``omega``): its ``<key>_<output>`` over the
    sensor-noise variance (``mse``: the GP's one-step error; ``history_ms``: what the command before explains),
    for the outputs that have one."""
    return {
        n: {o: r[f"{key}_{o}"] / r[f"noise_var_{o}"] for o in ("v", "omega") if f"{key}_{o}" in r}
        for n, r in gp["per_robot"].items()
    }


def _gp_values(run: Run, t: dict) -> dict:
    per = noise_ratios(run.gp)
    ratio = {o: {n: r[o] for n, r in per.items()} for o in ("v", "omega")}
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


def _td3_1_at(run: Run, t: dict) -> dict:
    """The default TD3_1 from ``t["start"]``, with its physical bounds and the paper's configuration beside it."""
    start, paper = t["start"], PAPER_CONFIGURATION in run.stage1["families"]
    return {
        **_settling(run, "td3_1", start),
        "bound": run.stage1["bound_steps"][start],
        "bound_action_range": run.stage1["bound_steps_action_range"][start],
        "paper_configuration": _settling(run, PAPER_CONFIGURATION, start) if paper else None,
    }


def _pid_origin(run: Run, t: dict) -> dict:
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


def _joint_values(run: Run, t: dict) -> dict:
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


def _adapt_values(run: Run, t: dict) -> dict:
    """TD3_1's recovery on the changed robot ``t["change"]`` (:func:`gptd3.evaluation.adapt.recovery`)."""
    r = recovery(run.adapt, t["change"])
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


VALUES = {
    "gp": _gp_values,
    "td3_1": _td3_1_at,
    "pid_origin": _pid_origin,
    "joint": _joint_values,
    "adapt": _adapt_values,
}
"""The functions the claims table names for the numbers behind a reading: ``(run, t) -> values``."""


# --------------------------------------------------------------------------------------------------
# What the sentences show beyond the values: (run, values, t) -> more numbers and comparisons
# --------------------------------------------------------------------------------------------------


def _settling_shown(run: Run, v: dict, t: dict) -> dict:
    """The default TD3_1 against the paper's steps: seeds that never settle, the bound, the threshold."""
    return {
        "n_unsettled": v["n_runs"] - v["n_settled"],
        "below_bound": t["paper_steps"] < v["bound_action_range"],
        "top_speed": run.cfg.robot.wheel_radius_m * run.cfg.stage1.action_range,
        "over_threshold": v["median"] is not None and v["median"] > t["max_steps"],
        "paper_family": PAPER_CONFIGURATION,
    }


def _pid_origin_shown(run: Run, v: dict, t: dict) -> dict:
    """How much faster TD3_1 is at least where PID never settles, and the wheel speed the path alone takes."""
    sc, horizon = run.cfg.scenario, run.cfg.scenario.episode_steps
    return {
        "horizon": horizon,
        "reduction_above": None if v["td3_1"] is None else 100 * (1 - v["td3_1"] / horizon),
        "path_wheel_speed": path_speed(sc.paths[sc.path]) / run.cfg.robot.wheel_radius_m,
    }


def _joint_shown(run: Run, v: dict, t: dict) -> dict:
    """Which baselines end within the tolerance of their slots, and which method earns the most reward."""
    rewards = {m: v[f"{m}_reward"] for m in ("ddpg", "td3", "gptd3")}
    best = max(rewards, key=rewards.get)
    return {
        "within": [m for m in ("ddpg", "td3") if v[f"{m}_final_e_d"] <= v["tol_m"]],
        "most_reward": best,
        "most_reward_value": rewards[best],
    }


def _adapt_shown(run: Run, v: dict, t: dict) -> dict:
    """The changed motor's strength and the recovery criterion (:mod:`gptd3.evaluation.adapt`), in percent."""
    return {
        "strength_pct": 100 * min(run.adapt["changes"][t["change"]]["motor_strength"]),
        "settled_pct": 100 * SETTLED,
        "max_n": MAX_N,
        "max_m": MAX_M,
        "ratio_limit": RATIO,
    }


SHOWN: dict[str, Callable[[Run, dict, dict], dict]] = {
    "settling": _settling_shown,
    "pid_origin": _pid_origin_shown,
    "gptd3_reward": lambda run, v, t: {"n_followers": len(run.cfg.robot_names) - 1},
    "joint_training": _joint_shown,
    "reward_literal": lambda run, v, t: {"outside": v["literal_final_error"] > run.cfg.stage1.reward.p_threshold_m},
    "td3_1_plant": lambda run, v, t: {"noise_pct": 100 * run.cfg.plant.speed_noise_frac},
    "adapt_motor": _adapt_shown,
}
"""By claim id or shared macro prefix: ``(run, values, t) -> dict``, what its sentences show beyond its values
(a difference, a unit, a comparison); they are not stored in the claims table, whose values stay the verdict's."""


def _claim(row: dict) -> Claim:
    """A row of ``claims.yaml`` as a :class:`Claim` (its paths formatted with its ``t``)."""
    t, values, requires = row.get("t", {}), row["values"], row.get("requires")
    return Claim(
        **{
            **row,
            "t": t,
            "shared": tuple(row.get("shared", ())),
            "metric": row["metric"].format(**t),
            "values": VALUES[values] if isinstance(values, str) else _paths(values),
            "requires": requires and requires.format(**t),
        }
    )


CLAIMS = [_claim(row) for row in yaml.safe_load((TEMPLATES / "claims.yaml").read_text())]
"""Every claim of the paper we compare with, and ours, in report order (``reports/templates/claims.yaml``)."""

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
