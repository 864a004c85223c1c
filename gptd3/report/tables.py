"""What REPORT.md's sections show beyond a lookup: their tables' rows and the numbers of their sentences.

Each function reads one run's metrics (or its configuration) and returns plain values for ``report.md.j2``
and ``state_gp.md.j2``: unit changes (m to mm, s to min), ratios, the largest or smallest of a list, which
entries are feasible or chosen. The templates word and format them; they compute nothing
(:mod:`gptd3.report.environment`). A section's wording that depends on its numbers branches on a value
computed here (a flag, a label), never on a comparison written in the template.
"""

from __future__ import annotations

import json
from collections import Counter
from typing import Any

from gptd3.core.config import Config
from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.report.claims import noise_ratios
from gptd3.report.runs import Run
from gptd3.report.tracking_findings import SELECTED
from gptd3.robot.mjcf import CHASSIS_BUILDS

BACKENDS = ("gp", "plant", "kinematic")
"""Backends of the tables, where present (``kinematic`` only beside the physics plant)."""

GRAVITY = 9.81
"""m/s², for the tyres' grip limit μg beside the motors' peak acceleration."""


TYRE_TARGET = 0.1
"""The tyres must keep more than this share of their static load (issue 40's target; the physics' unloaded
threshold, :data:`gptd3.robot.physics.UNLOADED_FRAC`, is the same 10 %)."""
MOTOR_KEYS = (
    "min_tyre_load_static",
    "peak_pitch_deg",
    "unloaded_share_random",
    "min_tyre_load_random",
    "peak_pitch_random_deg",
)
"""Metrics of the chassis measurements that runs before them lack (shown as n/a)."""


def _by_chassis(resp: dict) -> dict:
    """``{chassis: {motors: {robot: metrics}}}``; a run before the chassis dimension measured only its casters."""
    if set(resp) <= set(CHASSIS_BUILDS):
        return resp
    return {"casters": resp}


def motors(run: Run) -> dict | None:
    """The motor-response section (stage 01's ``motor_response``): its rows (per chassis, motor model and robot),
    the tyres' grip limit and per chassis and motor model the largest hold-sample bias over the robots and
    outputs against the noise, the tyres' smallest load in the step test and under random commands against
    :data:`TYRE_TARGET` and the leader's rise and reversal."""
    resp = run.data.get("motor_response")
    if not resp:
        return None
    resp = _by_chassis(resp)
    run_chassis = run.data.get("chassis", "casters")
    nan = float("nan")
    rows = [
        {
            "chassis": chassis,
            "label": label,
            "this_run": label == run.cfg.plant.motors and chassis == run_chassis,
            "robot": name,
            "m": {**dict.fromkeys(MOTOR_KEYS, nan), **m},
            "unloaded_ms": m["unloaded_s"] * 1000,
            "unloaded_random_pct": m.get("unloaded_share_random", nan) * 100,
        }
        for chassis, per_motors in resp.items()
        for label, per_robot in per_motors.items()
        for name, m in per_robot.items()
    ]
    worst = []
    for chassis, per_motors in resp.items():
        for label, per_robot in per_motors.items():
            ms = list(per_robot.values())
            bias = max([m["hold_bias_v"] for m in ms] + [m["hold_bias_omega"] for m in ms])
            step = min(m.get("min_tyre_load_static", nan) for m in ms)
            rand = min(m.get("min_tyre_load_random", nan) for m in ms)
            nominal = per_robot[next(iter(per_robot))]
            worst.append(
                {
                    "chassis": chassis,
                    "label": label,
                    "bias": bias,
                    "below_noise": bias < 1,
                    "step_load": step,
                    "step_unloaded_ms": max(m["unloaded_s"] for m in ms) * 1000,
                    "random_load": rand,
                    "random_unloaded_pct": max(m.get("unloaded_share_random", nan) for m in ms) * 100,
                    "tyres_held": bool(step > TYRE_TARGET and rand > TYRE_TARGET),
                    "measured_random": "min_tyre_load_random" in nominal,
                    "nominal": next(iter(per_robot)),
                    "rise_s": nominal["rise_s"],
                    "reversal_s": nominal["reversal_s"],
                }
            )
    return {
        "mu_g": GRAVITY * run.cfg.plant.physics.tyre_friction[0],
        "rows": rows,
        "worst": worst,
        "target_pct": TYRE_TARGET * 100,
    }


OUTPUTS = (("v", "v"), ("omega", "ω"))
"""The GP's outputs and their symbols in the tables."""


def gp_table(run: Run) -> dict:
    """The GP table: per robot and output its MSE, that over the noise variance and, where stage 02 measured it
    (``history``: the table has the column), the mean square the command before explains over the noise variance
    (:func:`gptd3.report.claims.noise_ratios`, the numbers the GP claim reads)."""
    mse, history = noise_ratios(run.gp), noise_ratios(run.gp, "history_ms")
    rows = [
        {
            "robot": name,
            "symbol": symbol,
            "mse": r[f"mse_{o}"],
            "over_noise": mse[name][o],
            "history": history[name].get(o),
        }
        for name, r in run.gp["per_robot"].items()
        for o, symbol in OUTPUTS
    ]
    return {"rows": rows, "history": "history_ms_v" in run.gp}


def bound(run: Run, start: str, b: str, median: float | None) -> dict:
    """The test scenario's bound on backend ``b`` from ``start`` (the earliest step the robot can be on the target
    at its top speed there) and the median settling step over it: ``known`` (stage 1 recorded it), ``why`` (what
    makes it infeasible, empty where feasible), ``steps`` and ``over`` (None where the median is)."""
    f = run.stage1.get("feasibility", {}).get(start, {}).get(b)
    if f is None:
        return {"known": False, "why": [], "steps": None, "over": None}
    if not f["feasible"]:
        return {"known": True, "why": f["why"], "steps": None, "over": None}
    steps = f["reach_bound_steps"]
    return {"known": True, "why": [], "steps": steps, "over": None if median is None else median / steps}


def settling_rows(run: Run, per_family: dict, families: list[str]) -> list[dict]:
    """One row per family, start and backend of ``per_family`` (``stage1.json`` or the ablations), with its
    bound (:func:`bound`)."""
    return [
        {"fam": fam, "start": start, "b": b, "d": d, "bound": bound(run, start, b, d["settling_step_median"])}
        for fam in families
        for start in STARTS
        for b in BACKENDS
        if (d := per_family[fam][start].get(b)) is not None
    ]


def stage1_families(s1: dict) -> list[str]:
    """The families of the stage-1 table: the variants of a selection have a table of their own."""
    variants = {f"{fam}_{v}" for k, fam in SELECTED.items() for v in s1.get(k, {}).get("variants", {})}
    return [f for f in s1["families"] if f not in variants]


VARIANT_TABLE = (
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
"""The rows of the training-dynamics table, where the run has them."""


def turns(clockwise_fraction: float) -> dict:
    """How the randomised variant's circles turn: ``counter``, ``clockwise``, ``either`` (equal probability) or
    ``mixed`` (clockwise with ``fraction``)."""
    kind = (
        "counter"
        if clockwise_fraction <= 0
        else "clockwise"
        if clockwise_fraction >= 1
        else "either"
        if clockwise_fraction == 0.5
        else "mixed"
    )
    return {"kind": kind, "fraction": clockwise_fraction}


def validation_set(s1: dict) -> dict:
    """The validation set in numbers: how many scenarios of each kind, how many feasible, which not."""
    vs = s1["validation_set"]
    return {
        "n": vs["n_scenarios"],
        "n_feasible": vs["n_feasible"],
        "kinds": list(Counter(sc["kind"] for sc in vs["scenarios"]).items()),
        "infeasible": [sc for sc in vs["scenarios"] if not sc["feasible"]],
    }


def dynamics(run: Run) -> dict | None:
    """The training-dynamics section, where stage 1 selected them: the validation set, how the circles turn, the
    ranking table's rows and the variants table's rows (seeds, and per start the median over the bound)."""
    s1 = run.stage1
    if not s1.get("train_dynamics"):
        return None
    ranking = [
        {"family": fam, "variant": v, "chosen": v == s1[key]["chosen"], "rank": i, "d": s1[key]["variants"][v]}
        for key, fam in SELECTED.items()
        if s1.get(key)
        for i, v in enumerate(s1[key]["ranking"], 1)
    ]
    variants = [
        {
            "fam": fam,
            "seeds": len(set(s1[fam]["origin"][b]["runs"])),
            "b": b,
            "starts": [
                {"d": s1[fam][s][b], "bound": bound(run, s, b, s1[fam][s][b]["settling_step_median"])} for s in STARTS
            ],
        }
        for fam in VARIANT_TABLE
        if fam in s1["families"]
        for b in BACKENDS
        if b in s1[fam]["origin"]
    ]
    return {
        "validation_set": validation_set(s1) if "validation_set" in s1 else None,
        "turns": turns(s1["randomisation"]["clockwise_fraction"]),
        "ranking": ranking,
        "variants": variants,
    }


def collisions(run: Run) -> dict:
    """The collisions paragraph: the contact distance (two body radii, mm) and the method with the most contacts
    on the true plant (None where no method's robots touch)."""
    s2 = run.stage2
    most = max(s2["methods"], key=lambda m: s2[m]["plant"]["contacts"])
    worst = s2[most]["plant"]
    return {
        "contact_mm": 2 * run.cfg.robot.body_radius_m * 1000,
        "most": most if worst["contacts"] > 0 else None,
        "contacts": worst["contacts"],
        "closest_mm": worst["closest_m"] * 1000,
    }


def reachability(run: Run) -> dict | None:
    """The keeping-up table: the settling tolerance and each path's outrun gaps in cm."""
    r = run.evaluate.get("reachability")
    if not r:
        return None
    paths = [
        {
            "name": p,
            "peak": d["peak_speed_m_s"],
            "gp": {"outrun_s": d["gp"]["outrun_s"], "gap_cm": 100 * d["gp"]["lag_bound_m"]},
            "true": {
                "outrun_s": d["true_steady_state"]["outrun_s"],
                "gap_cm": 100 * d["true_steady_state"]["lag_bound_m"],
            },
        }
        for p, d in r["paths"].items()
    ]
    return {"r": r, "tol_cm": 100 * r["settle_tol_m"], "paths": paths}


def plant_change(change: dict) -> list[tuple[str, Any]]:
    """A plant change (``PlantChange`` as JSON): only what differs from the unchanged plant, in percent where the
    report says percent (``report.md.j2``'s ``change`` macro words it)."""
    parts: list[tuple[str, Any]] = []
    if change["motor_strength"] != [1.0, 1.0]:
        parts.append(("motor_strength", change["motor_strength"]))
    if change["tyre_radius"] != [1.0, 1.0]:
        parts.append(("tyre_radius", change["tyre_radius"]))
    if change["payload_frac"]:
        parts.append(("payload_pct", 100 * change["payload_frac"]))
    if change["floor_friction"] != 1.0:
        parts.append(("floor_friction", change["floor_friction"]))
    if change["speed_noise_frac"] is not None:
        parts.append(("speed_noise_pct", 100 * change["speed_noise_frac"]))
    if change["mismatch"]:
        parts.append(("mismatch", True))
    if change.get("motors", "unchanged") != "unchanged":
        parts.append(("motors", change["motors"]))
    return parts


def robustness(run: Run) -> dict:
    """The robustness section: the changes, the hardest case, the infeasible changed robots, the stage-1 rows
    (which starts the changed robot can settle from) and the stage-2 methods."""
    rob = run.evaluate["robustness"]
    feas = rob.get("feasibility", {})
    stage1 = [
        {
            "sweep": sweep,
            "label": label,
            "fam": fam,
            "st": st,
            "feasible": {s: feas.get(sweep, {}).get(label, {}).get(s, {"feasible": True})["feasible"] for s in STARTS},
        }
        for sweep, per in rob["stage1"].items()
        for label, fams in per.items()
        for fam, st in fams.items()
    ]
    first = next(iter(next(iter(rob["stage2"].values())).values()))
    return {
        "changes": {k: plant_change(v) for k, v in rob["conditions"]["changes"].items()},
        "hardest": plant_change(rob["conditions"]["hardest"]),
        "infeasible": [
            {"label": label, "start": start, "why": f["why"]}
            for per in feas.values()
            for label, starts in per.items()
            for start, f in starts.items()
            if not f["feasible"]
        ],
        "stage1": stage1,
        "methods": [m for m in first if m != "improvement"],
    }


def adapt(run: Run) -> dict:
    """The adaptation section: the changes, where TD3_1 is fine-tuned, the table's conditions and rows (the GP
    each row plans or trains on and its held-out error) and the seconds of one refit and one fine-tuning."""
    a = run.adapt
    rows = []
    for label, per_f in a["controllers"].items():
        for fam, per_n in per_f.items():
            for n, conds in per_n.items():
                refit = a["gp"][label]["budgets"].get(n)
                err = a["gp"][label]["old"] if refit is None else refit["errors"][refit["chosen"]]
                chosen = None if refit is None else refit["chosen"]
                rows.append({"label": label, "fam": fam, "n": n, "gp": chosen, "score": err["score"], "conds": conds})
    # seconds of one refit per change (both candidates) and of one fine-tuning per seed, N = 100, M = 5000
    refit = [g["budgets"]["100"]["refit_seconds"] for g in a["gp"].values() if "100" in g["budgets"]]
    finetune = [d["seconds"]["5000"] for d in a["finetune_seconds"] if d["n"] == 100 and "5000" in d["seconds"]]
    return {
        "changes": {k: plant_change(v) for k, v in a["changes"].items()},
        "conditions": [*STARTS, *run.cfg.adapt.paths],
        "rows": rows,
        "refit_s": max(refit) if refit else None,
        "finetune_s": (min(finetune), max(finetune)) if finetune else None,
    }


def setting(cfg: Config) -> dict:
    """The run's geometry in the units the setting paragraph uses (mm, ms)."""
    return {
        "wheel_radius_mm": cfg.robot.wheel_radius_m * 1000,
        "axle_mm": cfg.robot.axle_length_m * 1000,
        "timestep_ms": cfg.plant.physics.timestep_s * 1000,
    }


def state_gp(run: Run) -> dict | None:
    """Stage 07's tables: the two GPs' inputs and per motor model, robot and output both one-step errors over the
    noise variance with their intervals, and the paper's error over the state-aware one; the stage's minutes."""
    sg = run.state_gp
    if not sg:
        return None
    base, aware = list(sg["inputs"])
    rows = []
    for m, per in sg["gp"].items():
        for r, b in per[base]["one_step"].items():
            for o, symbol in OUTPUTS:
                pair = {}
                for name, d in (("base", b[o]), ("aware", per[aware]["one_step"][r][o])):
                    ci = [x / d["noise_var"] for x in d["mse_ci95"]]
                    pair[name] = {"over_noise": d["mse_over_noise"], "ci": ci}
                ratio = b[o]["mse"] / per[aware]["one_step"][r][o]["mse"]
                rows.append({"motors": m, "robot": r, "symbol": symbol, **pair, "ratio": ratio})
    return {"sg": sg, "base": base, "aware": aware, "rows": rows, "minutes": sg["wall_seconds"] / 60}


def machine(run: Run, stage_metrics: tuple[str, ...]) -> dict:
    """Where the run's stages ran, from the ``machine`` record of each stage's metrics: one machine's record
    (``m``) with the torch kernels the pins chose, or how many machines or settings the stages differ in."""
    records = [m for n in stage_metrics if (m := getattr(run, n).get("machine"))]
    where = {json.dumps({k: v for k, v in m.items() if k != "torch_kernels"}, sort_keys=True) for m in records}
    torch = {m["torch_kernels"] for m in records} - {None}
    if len(where) != 1 or len(torch) > 1:
        return {"recorded": bool(records), "n_settings": max(len(where), len(torch)), "m": None, "torch": None}
    return {"recorded": True, "n_settings": 1, "m": records[0], "torch": next(iter(torch), None)}
