"""The reproduction report: the paper-claims table and ``reports/REPORT.md``, rendered from metrics only.

Every number in the report is formatted from ``reports/metrics/*.json`` by this module (never typed by
hand), so rerunning stage 05 rewrites the report and a test can check it against the metrics.
"""

from __future__ import annotations

import math
from typing import Any

import pandas as pd

from gptd3.evaluation import bootstrap_ci


def _median(vals: list[float]) -> float:
    return float(pd.Series(vals, dtype=float).median())


def fmt(x: Any, nd: int = 0) -> str:
    """A number as the report prints it (``never`` for a missing settling step)."""
    if x is None:
        return "never"
    if isinstance(x, float) and math.isnan(x):
        return "n/a"
    if isinstance(x, (int, float)):
        if nd == 0:
            return f"{x:.0f}"
        return f"{x:.{nd}f}"
    return str(x)


def steps(x: Any) -> str:
    """A settling step with its unit, or ``never``."""
    return "never" if x is None else f"{x:.0f} steps"


def lower(pct: float) -> str:
    """A reduction in percent as words: ``8.1 % lower`` or ``2.0 % higher``."""
    return f"{abs(pct):.1f} % {'lower' if pct >= 0 else 'higher'}"


def fmt_e(x: float) -> str:
    return f"{x:.2e}"


def _ci_steps(vals: list, horizon: int) -> list[float | None]:
    """Bootstrap CI of the median settling step, a run that never settles counting as later than any."""
    v = [horizon + 1 if x is None else x for x in vals]
    return [None if b > horizon else b for b in bootstrap_ci(v)]


def claims(gp: dict, s1: dict, s2: dict, ev: dict, cfg) -> list[dict]:
    """One row per claim of DESIGN section 4 (plus our reward-reading and plant rows).

    Each row: ``id, claim, paper, ours, criterion, held`` (True / False / None = not comparable), the
    numbers behind ``ours`` and the seeds and profile they came from.
    """
    prof = s1["profile"]
    n1, n2, nb = len(s1["seeds"]), len(s2["seeds"]), len(s2["baseline_seeds"])
    rows = []
    worst_v = max(r["mse_v"] / r["noise_var_v"] for r in gp["per_robot"].values())
    worst_w = max(r["mse_omega"] / r["noise_var_omega"] for r in gp["per_robot"].values())
    rows.append(
        {
            "id": "gp_mse",
            "claim": "GP fit MSE (Table 3)",
            "paper": "v 0.00168, ω 0.00197 (units not stated)",
            "ours": f"v {fmt_e(gp['mse_v'])} (m/s)², ω {fmt_e(gp['mse_omega'])} (rad/s)²; "
            f"MSE / noise variance ≤ {worst_v:.2f} (v), {worst_w:.2f} (ω) on every robot",
            "criterion": "GP error below the sensor-noise variance on every robot "
            "(the paper's point: the GP filters noise)",
            "held": bool(worst_v < 1 and worst_w < 1),
            "seeds": "5 robots, 1 fit each",
            "profile": gp["profile"],
            "values": {
                "mse_v": gp["mse_v"],
                "mse_omega": gp["mse_omega"],
                "worst_ratio_v": worst_v,
                "worst_ratio_omega": worst_w,
            },
        }
    )
    t_o = s1["td3_1"]["origin"]["gp"]
    ci_o = _ci_steps(t_o["settling_steps"], cfg.scenario.episode_steps)
    pid_o = s1["pid"]["origin"]["gp"]
    bound_o = s1["bound_steps"]["origin"]
    rows.append(
        {
            "id": "td3_1_origin",
            "claim": "TD3_1 settles from the trained start (0, 0)",
            "paper": "350 steps",
            "ours": f"{steps(t_o['settling_step_median'])} (95% CI {fmt(ci_o[0])}–{fmt(ci_o[1])}), "
            f"{t_o['settled_fraction']:.0%} of seeds; physical bound {bound_o}",
            "criterion": "every seed settles, median ≤ 2 × the paper's 350",
            "held": bool(
                t_o["settled_fraction"] == 1
                and t_o["settling_step_median"] is not None
                and t_o["settling_step_median"] <= 700
            ),
            "seeds": f"{n1} TD3_1 seeds",
            "profile": prof,
            "values": {"median": t_o["settling_step_median"], "ci95": ci_o, "bound": bound_o},
        }
    )
    pid_steps = pid_o["settling_step_median"]
    red = (
        None
        if pid_steps is None or t_o["settling_step_median"] is None
        else 100 * (1 - t_o["settling_step_median"] / pid_steps)
    )
    horizon = cfg.scenario.episode_steps
    if pid_steps is None and t_o["settling_step_median"] is not None:
        floor = 100 * (1 - t_o["settling_step_median"] / horizon)
        red_txt = f"PID never settles in {horizon} steps: reduction > {floor:.0f} %"
    elif pid_steps is None:
        red_txt = f"neither PID nor TD3_1 settles in {horizon} steps"
    else:
        red_txt = f"PID {steps(pid_steps)}, TD3_1 {steps(t_o['settling_step_median'])}" + (
            f", reduction {red:.0f} %" if red is not None else ""
        )
    rows.append(
        {
            "id": "pid_origin",
            "claim": "PID (paper gains) settles from (0, 0); TD3_1 75 % faster",
            "paper": "1500 steps (TD3_1 75 % fewer)",
            "ours": red_txt,
            "criterion": "PID settles within 2 × 1500 steps and TD3_1 needs ≥ 75 % fewer",
            "held": bool(pid_steps is not None and pid_steps <= 3000 and red is not None and red >= 75),
            "seeds": "deterministic (1 run)",
            "profile": prof,
            "values": {"pid": pid_steps, "reduction_pct": red},
        }
    )
    t_u = s1["td3_1"]["untrained"]["gp"]
    ci_u = _ci_steps(t_u["settling_steps"], cfg.scenario.episode_steps)
    rows.append(
        {
            "id": "td3_1_untrained",
            "claim": "TD3_1 from the untrained start (2.2, 0.1)",
            "paper": "750 steps",
            "ours": f"{steps(t_u['settling_step_median'])} (95% CI {fmt(ci_u[0])}–{fmt(ci_u[1])}), "
            f"{t_u['settled_fraction']:.0%} of seeds",
            "criterion": "every seed settles, median ≤ 1000",
            "held": bool(
                t_u["settled_fraction"] == 1
                and t_u["settling_step_median"] is not None
                and t_u["settling_step_median"] <= 1000
            ),
            "seeds": f"{n1} TD3_1 seeds",
            "profile": prof,
            "values": {"median": t_u["settling_step_median"], "ci95": ci_u},
        }
    )
    pid_u = s1["pid"]["untrained"]["gp"]
    rows.append(
        {
            "id": "pid_untrained",
            "claim": "PID fails from the untrained start",
            "paper": "fails",
            "ours": "fails (never settles)"
            if pid_u["settling_step_median"] is None
            else f"settles at {fmt(pid_u['settling_step_median'])}",
            "criterion": "PID never settles",
            "held": pid_u["settling_step_median"] is None,
            "seeds": "deterministic (1 run)",
            "profile": prof,
            "values": {"pid": pid_u["settling_step_median"]},
        }
    )
    kan = s1["kanayama"]
    rows.append(
        {
            "id": "kanayama",
            "claim": "(ours) Kanayama tracking law, same limits",
            "paper": "not in the paper",
            "ours": f"settles at {fmt(kan['origin']['gp']['settling_step_median'])} from (0, 0) and "
            f"{fmt(kan['untrained']['gp']['settling_step_median'])} from (2.2, 0.1)",
            "criterion": "—",
            "held": None,
            "seeds": "deterministic (1 run)",
            "profile": prof,
            "values": {
                "origin": kan["origin"]["gp"]["settling_step_median"],
                "untrained": kan["untrained"]["gp"]["settling_step_median"],
            },
        }
    )
    imp = s2["improvement"]["gp"]
    rows.append(
        {
            "id": "gptd3_reward",
            "claim": "TD3_1 + TD3_2 over TD3_1 alone, 4 followers: total reward",
            "paper": "+20.93",
            "ours": f"{imp['total_reward_delta_median']:+.2f} (95% CI {imp['total_reward_delta_ci95'][0]:+.2f} to "
            f"{imp['total_reward_delta_ci95'][1]:+.2f})",
            "criterion": "the gain's 95% CI is above 0 (its size depends on the reward's units)",
            "held": bool(imp["total_reward_delta_ci95"][0] > 0),
            "seeds": f"{n2} TD3_2 seeds, paired",
            "profile": prof,
            "values": {"median": imp["total_reward_delta_median"], "ci95": imp["total_reward_delta_ci95"]},
        }
    )
    rows.append(
        {
            "id": "gptd3_k960",
            "claim": "TD3_1 + TD3_2: reward before k = 960",
            "paper": "+7 %",
            "ours": f"{imp['reward_k960_gain_pct_median']:+.1f} % "
            f"(95% CI {imp['reward_k960_gain_pct_ci95'][0]:+.1f} to "
            f"{imp['reward_k960_gain_pct_ci95'][1]:+.1f} %); e_c {lower(imp['e_c_k960_reduction_pct_median'])} "
            f"before k = 960, {lower(imp['e_c_reduction_pct_median'])} over the episode",
            "criterion": "median gain ≥ 7 % and its 95% CI above 0",
            "held": bool(imp["reward_k960_gain_pct_median"] >= 7 and imp["reward_k960_gain_pct_ci95"][0] > 0),
            "seeds": f"{n2} TD3_2 seeds, paired",
            "profile": prof,
            "values": {
                "median": imp["reward_k960_gain_pct_median"],
                "ci95": imp["reward_k960_gain_pct_ci95"],
                "e_c_reduction_pct_median": imp["e_c_reduction_pct_median"],
            },
        }
    )
    g, dd, tt = s2["gptd3"]["gp"], s2["ddpg"]["gp"], s2["td3"]["gp"]
    tol = cfg.scenario.settle_tol_m
    rows.append(
        {
            "id": "joint_training",
            "claim": "DDPG and TD3 trained directly on the multi-agent task",
            "paper": "do not converge (Fig. 5); GPTD3 does",
            "ours": f"final slot error: DDPG {dd['final_e_d']:.3f} m, TD3 {tt['final_e_d']:.3f} m, GPTD3 "
            f"{g['final_e_d']:.3f} m; total reward {dd['total_reward_median']:.1f} / {tt['total_reward_median']:.1f}"
            f" / {g['total_reward_median']:.1f}",
            "criterion": f"DDPG and TD3 end > {tol:g} m from the slots, GPTD3 within, and GPTD3 earns the most reward",
            "held": bool(
                dd["final_e_d"] > tol
                and tt["final_e_d"] > tol
                and g["final_e_d"] <= tol
                and g["total_reward_median"] > max(dd["total_reward_median"], tt["total_reward_median"])
            ),
            "seeds": f"{nb} seeds each, GPTD3 {n2}",
            "profile": prof,
            "values": {
                "ddpg_final_e_d": dd["final_e_d"],
                "td3_final_e_d": tt["final_e_d"],
                "gptd3_final_e_d": g["final_e_d"],
            },
        }
    )
    lit = ev["stage1_ablations"].get("td3_1_literal", {})
    if lit:
        lo, lu = lit["origin"]["gp"], lit["untrained"]["gp"]
        rows.append(
            {
                "id": "reward_literal",
                "claim": "The dual-layer reward (eqs. 14-20) trains TD3_1",
                "paper": "yes (it is the paper's reward)",
                "ours": f"literal reading: {lo['settled_fraction']:.0%} / {lu['settled_fraction']:.0%} of seeds settle "
                f"(final error {lo['final_error_median']:.2f} m); with our added dense term: "
                f"{t_o['settled_fraction']:.0%} / {t_u['settled_fraction']:.0%}",
                "criterion": "the literal reading settles from both starts in every seed",
                "held": bool(lo["settled_fraction"] == 1 and lu["settled_fraction"] == 1),
                "seeds": f"{len(ev['seeds']['ablations']['literal_seeds'])} literal seeds, {n1} default",
                "profile": prof,
                "values": {"literal_origin": lo["settled_fraction"], "literal_untrained": lu["settled_fraction"]},
            }
        )
    tp_o, tp_u = s1["td3_1"]["origin"]["plant"], s1["td3_1"]["untrained"]["plant"]
    rows.append(
        {
            "id": "td3_1_plant",
            "claim": "(ours) TD3_1 on the true plant with 3 % sensor noise",
            "paper": "not tested",
            "ours": f"settles in {tp_o['settled_fraction']:.0%} (origin) and "
            f"{tp_u['settled_fraction']:.0%} (untrained) "
            f"of runs; median {fmt(tp_o['settling_step_median'])} / {fmt(tp_u['settling_step_median'])} steps",
            "criterion": "≥ 80 % of runs settle from both starts",
            "held": bool(tp_o["settled_fraction"] >= 0.8 and tp_u["settled_fraction"] >= 0.8),
            "seeds": f"{n1} seeds × {cfg.stage1.eval_plant_episodes} noise runs",
            "profile": prof,
            "values": {"origin": tp_o["settled_fraction"], "untrained": tp_u["settled_fraction"]},
        }
    )
    ip = s2["improvement"].get("plant")
    if ip:
        rows.append(
            {
                "id": "gptd3_plant",
                "claim": "(ours) TD3_2's compensation on the true plant",
                "paper": "not tested",
                "ours": f"e_c {lower(ip['e_c_reduction_pct_median'])} "
                f"(95% CI of the reduction {ip['e_c_reduction_pct_ci95'][0]:+.1f} "
                f"to {ip['e_c_reduction_pct_ci95'][1]:+.1f} %); total reward {ip['total_reward_delta_median']:+.2f}",
                "criterion": "the e_c reduction's 95% CI is above 0",
                "held": bool(ip["e_c_reduction_pct_ci95"][0] > 0),
                "seeds": f"{n2} seeds × {cfg.stage2.eval_plant_episodes} noise runs, paired",
                "profile": prof,
                "values": {"median": ip["e_c_reduction_pct_median"], "ci95": ip["e_c_reduction_pct_ci95"]},
            }
        )
    return rows


def verdict(h: bool | None) -> str:
    return {True: "held", False: "**not held**", None: "—"}[h]


def claims_markdown(rows: list[dict]) -> str:
    lines = ["| claim | paper | ours | criterion | verdict | seeds |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(
            f"| {r['claim']} | {r['paper']} | {r['ours']} | {r['criterion']} | {verdict(r['held'])} | {r['seeds']} |"
        )
    return "\n".join(lines)


def claims_frame(rows: list[dict]) -> pd.DataFrame:
    return pd.DataFrame([{k: r[k] for k in ("claim", "paper", "ours", "held", "seeds")} for r in rows])


def timings_markdown(t: dict) -> str:
    lines = ["| stage | wall time (s) |", "|---|---|"]
    for k, v in t.items():
        if k in ("total", "total_minutes"):
            continue
        lines.append(f"| {k} | {v:.0f} |")
    lines.append(f"| **total** | **{t['total']:.0f} ({t['total_minutes']:.1f} min)** |")
    return "\n".join(lines)


def render_results(ev: dict) -> str:
    """The README's results section (copied there between markers by ``make readme``)."""
    return (
        f"Profile **{ev['profile']}**; seeds: stage 1 {ev['seeds']['stage1']}, stage 2 {ev['seeds']['stage2']}, "
        f"DDPG/TD3 {ev['seeds']['baselines']}. Intervals are bootstrap 95 % CIs over seeds.\n\n"
        + claims_markdown(ev["claims"])
        + "\n\nWall time per stage (2 cores):\n\n"
        + timings_markdown(ev["timings"])
        + "\n"
    )


def _table(header: list[str], rows: list[list[str]]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(out)


METHOD_NOTES = """\
* **Plant and data.** Khepera I geometry (r = 7.5 mm, L = 52 mm), wheel limit 50 rad/s. Five robots,
  each with its own hidden per-wheel actuator map `w = k·sign(u)·max(|u| − d, 0)·(1 − b|u|/50)` (gain,
  dead zone, sag; `params.yaml`). 200 samples per robot, commands uniform in [−50, 50]², measured v, ω with
  Gaussian noise of std 3 % of the value.
* **GP (eqs. 8–13).** Per robot a batch-independent two-output GPyTorch ExactGP, ARD RBF × scale kernel,
  constant mean, per-output noise, standardised inputs and outputs, exact marginal likelihood.
* **TD3_1 inputs.** Robot-frame errors (e_x, e_y) to the target, their running sums over control steps and
  their one-step changes: 6 numbers. Actor: two independent paths (x inputs → u_x, y inputs → u_y), three
  fully connected layers each, ReLU and tanh; range ±40 per channel; wheels u_l = u_x − u_y, u_r = u_x + u_y.
* **Stage-1 reward (eqs. 14–20).** R1 (e_d > 0.35 m) = k_d (e_d(k−1) − e_d(k)) + R_a + k_p (Δp_follower −
  Δp_target), R_a = +0.2 if the wheel-command norm ≥ 10 else −2; R2 = k_dx (|e_x|(k−1) − |e_x|(k)) + k_dy (…) +
  exp(−|θ|/2π) − 1 with θ the heading error to the leader; regime chosen from the error before the action
  (Algorithm 1). **Our default adds one term, −k_e·e_d every step (k_e = {k_e:g}):** potential changes
  telescope, so on their own they say nothing about arriving early or staying close, and the literal
  reading pays R_a and R_dp for circling outside the threshold (see the reward-reading row above).
* **PID.** The paper's gains on the same robot-frame errors, as continuous-time gains (integral = running
  sum × control period, derivative = change / control period); same clipping and mixing as TD3_1.
* **Kanayama (ours).** v = v_r cos e_θ + K_x e_x, ω = ω_r + v_r (K_y e_y + K_θ sin e_θ) with the reference's
  speed and turn rate, gains for Khepera scale (`baselines.kanayama`).
* **Stage 2 (eq. 21).** e_d: distance to the follower's V slot; e_c = Σ_j |(p_i − p_j) − R(θ_leader)(s_i − s_j)|;
  reward 50 Δe_d + 1 Δe_c, no termination. TD3_2: one SB3 TD3 shared by the four followers (an SB3
  VecEnv presents each follower as a sub-environment, one replay buffer), input = the other followers'
  positions in the follower's frame + the frozen TD3_1 action, output ±2.5 added to TD3_1's action.
  TD3_2 seed s runs on TD3_1 seed s, which pairs the improvements.
* **Metrics.** Settling step: first physics step after which the position error stays below 0.05 m to the
  end of the 3000-step episode. Physical bound: first k at which the target is within reach at top speed.
"""


def render_report(ev: dict, gp: dict, s1: dict, s2: dict, k_e: float | None = None) -> str:
    """``reports/REPORT.md`` from the metrics of stages 02-05."""
    k_e = ev.get("k_e", k_e if k_e is not None else float("nan"))
    parts = [
        "# GPTD3 reproduction report",
        "",
        "Generated by stage 05 (`notebooks/05_evaluate.ipynb`) from `reports/metrics/*.json`; do not edit by hand. "
        "Rerun with `dvc repro`.",
        "",
        render_results(ev),
        "## Stage 1: single-robot tracking",
        "",
        "![Fig. 7 analogue, GP environment](figures/stage1_fig7.png)",
        "",
        "![Fig. 7 analogue, true plant](figures/stage1_fig7_plant.png)",
        "",
        "![TD3_1 learning curves](figures/stage1_learning_curves.png)",
        "",
    ]
    fams = [f for f in ("pid", "kanayama", "td3_1") if f in s1]
    rows = []
    for f in fams:
        for start in ("origin", "untrained"):
            for b in ("gp", "plant"):
                d = s1[f][start][b]
                rows.append(
                    [
                        f,
                        start,
                        b,
                        fmt(d["settling_step_median"]),
                        f"{d['settled_fraction']:.0%}",
                        f"{d['iae_median']:.3f}",
                        fmt(d["rmse_median"], 4),
                        f"{d['reward_median']:.1f}",
                    ]
                )
    parts += [
        _table(
            [
                "controller",
                "start",
                "backend",
                "settling step (median)",
                "settled",
                "IAE (m·s)",
                "RMSE after settling (m)",
                "reward",
            ],
            rows,
        ),
        "",
    ]
    parts += [
        "### Reward readings and the value of the GP model",
        "",
        "TD3_1 variants on both backends (median over seeds; settled fraction over seeds × noise runs):",
        "",
    ]
    rows = []
    for fam, per in ev["stage1_ablations"].items():
        for start in ("origin", "untrained"):
            for b in ("gp", "plant"):
                d = per[start][b]
                rows.append(
                    [
                        fam,
                        start,
                        b,
                        fmt(d["settling_step_median"]),
                        f"{d['settled_fraction']:.0%}",
                        f"{d['iae_median']:.3f}",
                        f"{d['final_error_median']:.3f}",
                    ]
                )
    parts += [
        _table(["TD3_1 variant", "start", "backend", "settling step", "settled", "IAE (m·s)", "final error (m)"], rows),
        "",
        "`td3_1`: trained in the GP models with our default reward; `td3_1_literal`: the literal reading of "
        "eqs. 14–20; `td3_1_nominal`: trained in the nominal kinematic model (ideal actuators, no GP).",
        "",
        "![value of the GP model](figures/evaluate_gp_value.png)",
        "",
    ]
    parts += [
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
    ]
    rows = []
    for m in ("td3_1", "gptd3", "ddpg", "td3", "classical"):
        for b in ("gp", "plant"):
            if m in s2 and b in s2[m]:
                d = s2[m][b]
                rows.append(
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
                )
    parts += [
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
    ]
    rows = []
    for label, per in ev["residual"].items():
        for b, imp in per.items():
            if imp:
                rows.append(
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
    parts += [
        "### The residual-policy question: does TD3_2 need the TD3_1 action?",
        "",
        _table(
            ["TD3_2 input", "backend", "e_c reduction vs TD3_1", "95% CI", "total reward gain", "95% CI", "seeds"], rows
        ),
        "",
    ]
    gen = ev["generalisation"]
    meta = gen["grid"]
    rows = []
    for path, per in gen["paths"].items():
        for fam, d in per.items():
            rows.append([path, fam, f"{d['settled_fraction']:.0%}", fmt(d["settling_step_median"]), str(d["n_runs"])])
    parts += [
        "## Generalisation: start poses and leader paths",
        "",
        f"{meta['n_starts']} starts: a {meta['n']} × {meta['n']} grid over x ∈ [{meta['x_m'][0]:g}, "
        f"{meta['x_m'][1]:g}] m, y ∈ [{meta['y_m'][0]:g}, {meta['y_m'][1]:g}] m, each with headings "
        f"{', '.join(f'{h:.2f}' for h in meta['headings_rad'])} rad; GP backend; TD3_1 counts every seed.",
        "",
        _table(["path", "controller", "settled", "median settling step", "runs"], rows),
        "",
        "![generalisation heat maps](figures/evaluate_generalisation.png)",
        "",
    ]
    rob = ev["robustness"]
    rows = []
    for sweep, per in rob["stage1"].items():
        for label, fams_d in per.items():
            for fam, st in fams_d.items():
                rows.append(
                    [
                        sweep,
                        label,
                        fam,
                        f"{st['origin']['settled_fraction']:.0%}",
                        f"{st['untrained']['settled_fraction']:.0%}",
                        f"{st['origin']['iae_median']:.3f}",
                        f"{st['origin']['final_error_median']:.3f}",
                    ]
                )
    parts += [
        "## Robustness on the true plant",
        "",
        f"Sweeps: speed-noise std {rob['conditions']['noise_fracs']} of the value; wheel gain × "
        f"{rob['conditions']['gain_scales']}; actuator mismatch (each robot really has the map of "
        f"{rob['conditions']['mismatch']}); hardest = all three at once.",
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
            rows,
        ),
        "",
    ]
    rows = []
    for sweep, per in rob["stage2"].items():
        for label, d in per.items():
            imp = d.get("improvement", {})
            rows.append(
                [sweep, label]
                + [f"{d[m]['mean_e_c']:.4f}" for m in ("td3_1", "gptd3", "classical")]
                + [f"{imp['e_c_reduction_pct_median']:+.2f} %" if imp else "n/a"]
            )
    parts += [
        "Stage 2 (mean e_c in m):",
        "",
        _table(["sweep", "level", "TD3_1", "GPTD3", "classical", "GPTD3 e_c reduction"], rows),
        "",
    ]
    parts += ["## Findings beyond the paper", "", findings(ev, s1, s2), ""]
    parts += ["## Method notes (our readings of the paper)", "", METHOD_NOTES.format(k_e=k_e), ""]
    parts += ["## What did not reproduce, and why we think so", "", not_reproduced(ev, s1, s2), ""]
    parts += ["## Timings", "", timings_markdown(ev["timings"]), ""]
    return "\n".join(parts)


def _slower(gp_trained: dict, nominal: dict) -> str:
    """' The nominal-model policy settles N× later ...' when both settle in every run from both starts."""
    ratios = []
    for s_ in ("origin", "untrained"):
        a, b = gp_trained[s_]["plant"], nominal[s_]["plant"]
        if a["settled_fraction"] < 1 or b["settled_fraction"] < 1:
            return ""
        ratios.append(b["settling_step_median"] / a["settling_step_median"])
    return (
        f" Both always settle, but the nominal-model policy needs {ratios[0]:.1f}× / {ratios[1]:.1f}× as many "
        "steps: what the GP models learned about the hidden actuators is what the plant rewards."
    )


def residual_finding(w: dict, wo: dict) -> str:
    """TD3_2 with vs without the TD3_1 action in its input, paired on the seeds both were trained with."""
    # Compare on the seeds both variants were trained with (TD3_2 seed s runs on TD3_1 seed s), so the
    # difference is paired and not a 6-seed median against a 3-seed one.
    common = [s_ for s_ in wo["seeds"] if s_ in w["seeds"]]
    w_c = [w["e_c_reduction_pct"][w["seeds"].index(s_)] for s_ in common]
    wo_c = [wo["e_c_reduction_pct"][wo["seeds"].index(s_)] for s_ in common]
    diffs = [a - b for a, b in zip(w_c, wo_c, strict=True)]
    if all(d > 0 for d in diffs):
        verdict_ = ": with the action input TD3_2 does better on every seed."
    elif all(d < 0 for d in diffs):
        verdict_ = ": without the action input TD3_2 does better on every seed."
    else:
        verdict_ = f": the sign changes between seeds, so {len(common)} seeds do not settle the question."
    return (
        "* **Does TD3_2 need the TD3_1 action?** On the seeds both variants were trained with "
        f"({', '.join(str(s_) for s_ in common)}), TD3_2 lowers e_c in the GP models by a median "
        f"{_median(w_c):.1f} % with the TD3_1 action in its input and {_median(wo_c):.1f} % without it "
        f"(paired differences {', '.join(f'{d:+.1f}' for d in diffs)} percentage points)" + verdict_
    )


def findings(ev: dict, s1: dict, s2: dict) -> str:
    """What our extra experiments show, in sentences built from the metrics."""
    out = []
    t, k = s1["td3_1"], s1["kanayama"]
    out.append(
        "* **Kanayama vs TD3_1 (GP models).** From (0, 0) TD3_1 settles at "
        f"{steps(t['origin']['gp']['settling_step_median'])} (median), "
        f"Kanayama at {steps(k['origin']['gp']['settling_step_median'])}; from (2.2, 0.1) TD3_1 at "
        f"{steps(t['untrained']['gp']['settling_step_median'])}, Kanayama at "
        f"{steps(k['untrained']['gp']['settling_step_median'])}. Integrated error from (0, 0): TD3_1 "
        f"{t['origin']['gp']['iae_median']:.2f} m·s, Kanayama {k['origin']['gp']['iae_median']:.2f} m·s."
        + (
            " A tracking law that knows the reference's speed and turn rate is a far stronger baseline than the "
            "paper's PID, which settles from neither start."
            if all(
                k[s_]["gp"]["settled_fraction"] == 1 and s1["pid"][s_]["gp"]["settled_fraction"] == 0
                for s_ in ("origin", "untrained")
            )
            else ""
        )
    )
    ab = ev["stage1_ablations"]
    if "td3_1_nominal" in ab:
        n, g = ab["td3_1_nominal"], ab["td3_1"]
        out.append(
            "* **The value of the GP model.** On the true plant, TD3_1 trained in the GP models settles in "
            f"{g['origin']['plant']['settled_fraction']:.0%} / {g['untrained']['plant']['settled_fraction']:.0%} "
            "of runs "
            f"(median {steps(g['origin']['plant']['settling_step_median'])} / "
            f"{steps(g['untrained']['plant']['settling_step_median'])}); trained in the nominal kinematic model it "
            "settles in "
            f"{n['origin']['plant']['settled_fraction']:.0%} / {n['untrained']['plant']['settled_fraction']:.0%} "
            f"(median {steps(n['origin']['plant']['settling_step_median'])} / "
            f"{steps(n['untrained']['plant']['settling_step_median'])}), from (0, 0) / (2.2, 0.1)." + _slower(g, n)
        )
    res = ev["residual"]
    w, wo = res["with_action"].get("gp"), res["without_action"].get("gp")
    if w and wo:
        out.append(residual_finding(w, wo))
    c, g, t3 = (s2[m_]["gp"] for m_ in ("classical", "gptd3", "td3"))
    out.append(
        "* **A classical formation law (ours: Kanayama on each slot, slot targets nudged by a consensus term).** "
        f"In the GP models it earns a total reward of {c['total_reward_median']:.2f} against GPTD3's "
        f"{g['total_reward_median']:.2f} (TD3 from scratch {t3['total_reward_median']:.2f}), ends "
        f"{c['final_e_d']:.3f} m from its slots (GPTD3 {g['final_e_d']:.3f} m) and keeps a mean formation error "
        f"e_c of {c['mean_e_c']:.3f} m (GPTD3 {g['mean_e_c']:.3f} m)."
        + (
            " On the paper's own reward a hand-written law does at least as well as the learned compensation; "
            "GPTD3's advantage is the shape of the formation on the way to the slots."
            if c["total_reward_median"] >= g["total_reward_median"] and c["mean_e_c"] > g["mean_e_c"]
            else ""
        )
    )
    gen = ev["generalisation"]["paths"]
    parts = [
        f"{p}: TD3_1 {d['td3_1']['settled_fraction']:.0%}, Kanayama {d['kanayama']['settled_fraction']:.0%}, "
        f"PID {d['pid']['settled_fraction']:.0%}"
        for p, d in gen.items()
    ]
    out.append(
        "* **Generalisation** (settled fraction over the start grid; TD3_1 only ever trained on the circle): "
        + "; ".join(parts)
        + "."
    )
    rob = ev["robustness"]["stage1"]
    worst_gain = f"{min(ev['robustness']['conditions']['gain_scales']):g}"
    g7, hh = rob["gain"][worst_gain], rob["hardest"]["hardest"]

    def both(d):
        return f"{d['origin']['settled_fraction']:.0%} / {d['untrained']['settled_fraction']:.0%}"

    def noise_range(fam):
        vals = [v[fam][s_]["settled_fraction"] for v in rob["noise"].values() for s_ in ("origin", "untrained")]
        return f"{min(vals):.0%}–{max(vals):.0%}"

    out.append(
        f"* **Robustness.** With wheel gain × {worst_gain}, TD3_1 settles in {both(g7['td3_1'])} of runs, "
        f"Kanayama in {both(g7['kanayama'])}; in the hardest case TD3_1 {both(hh['td3_1'])}, Kanayama "
        f"{both(hh['kanayama'])} (origin / untrained). Over the noise sweep TD3_1's settled fraction ranges "
        f"{noise_range('td3_1')}, Kanayama's {noise_range('kanayama')}."
    )
    r2 = ev["robustness"]["stage2"]
    i_h = r2["hardest"]["hardest"].get("improvement")
    if i_h:
        out.append(
            f"* **TD3_2 under the hardest plant** changes e_c by {-i_h['e_c_reduction_pct_median']:+.1f} % "
            "relative to TD3_1 alone."
        )
    return "\n".join(out)


def not_reproduced(ev: dict, s1: dict, s2: dict) -> str:
    """Bullet points for every claim not held, each with our explanation."""
    why = {
        "td3_1_origin": "The paper's 350 steps is below our physical bound (the target starts 0.8 m away and runs "
        "ahead at 0.168 m/s; at 0.375 m/s top speed no robot can be within reach before that "
        "bound), so their convergence criterion must be looser than our 0.05 m settling tolerance.",
        "pid_origin": "With the paper's gains PID lags the moving target: the proportional gains on metres are "
        "small next to the wheel speed the path needs (≈22 rad/s), so the error only shrinks "
        "through the slow integral; with dead zones and gain losses in the GP models it does not get "
        "below 0.05 m within 30 s. The paper's 1500 steps may use a looser criterion or another "
        "discretisation of the integral.",
        "pid_untrained": "PID reached the tolerance from the untrained start in our setting.",
        "td3_1_untrained": "TD3_1 did not settle within 1000 steps in every seed.",
        "gptd3_reward": "The reward is a sum of potential changes, so the episode total depends only on the first "
        "and last errors; a compensation that helps during the transient changes the total little.",
        "gptd3_k960": "TD3_2's correction is at most ±2.5 rad/s on top of TD3_1's ±40: while TD3_1 saturates the "
        "wheels in the transient (k ≤ 960) there is little room left to change the formation.",
        "joint_training": "In our setting the four followers share one policy and one replay buffer (four "
        "transitions per step, as for TD3_2) and each follower's reward is dominated by its own slot error "
        "(k_d2 = 50 against k_c = 1), so the joint task is close to four copies of a single-robot task: TD3 "
        "learns it from scratch in the same budget, DDPG less reliably. The paper does not say how its "
        "DDPG/TD3 baselines observed the other agents or shared parameters; without sharing, or with a "
        "stronger coupling term, joint training is harder.",
        "reward_literal": "The literal reading pays +r1 and k_p·(Δp_follower − Δp_target) every step outside the "
        "threshold, and only potential changes plus a non-positive heading term inside, so the "
        "learned policy circles outside the threshold instead of arriving.",
        "td3_1_plant": "The plant's actuator effects and noise differ from the GP model TD3_1 was trained in.",
        "gptd3_plant": "The compensation learned in the GP models does not transfer to the true plant.",
        "gp_mse": "The GP did not filter the noise on every robot.",
    }
    items = [
        f"* **{r['claim']}** — paper: {r['paper']}; ours: {r['ours']}. {why.get(r['id'], '')}"
        for r in ev["claims"]
        if r["held"] is False
    ]
    return "\n".join(items) if items else "Every claim we could compare held under its criterion."


def sync_readme(readme: str = "README.md", results: str = "reports/results.md") -> bool:
    """Copy the generated results section into README.md between its markers. Returns True if changed."""
    import re
    from pathlib import Path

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
