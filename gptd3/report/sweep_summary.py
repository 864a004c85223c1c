"""A sweep's ``summary.md`` (:mod:`gptd3.sweep`): its ``summary.json`` as tables, one per score."""

from __future__ import annotations

from gptd3.evaluation.ablations import ABLATIONS


def _num(x: float | None, fmt: str = "{:.0f}") -> str:
    return "never" if x is None else fmt.format(x)


def _ci(pair: list, fmt: str = "{:.0f}") -> str:
    return f"[{_num(pair[0], fmt)}, {_num(pair[1], fmt)}]"


def summary_markdown(summary: dict) -> str:
    """A table: one row per setting and start (settling median [CI], settled fraction, IAE median [CI])."""
    lines = _test_start_lines(summary) + _validation_lines(summary)
    if all("plant" in s for s in summary["settings"]):
        lines += _plant_lines(summary)
    return "\n".join(lines) + "\n"


def _test_start_lines(summary: dict) -> list[str]:
    """The title, what the numbers are, and the table of the test starts on the GP backend."""
    lines = [
        f"# Sweep `{summary['name']}` ({summary['stage']}, {summary['family']}, {summary['profile']} profile)",
        "",
        f"Seeds {summary['seeds']}; GP backend; medians over seeds with bootstrap 95 % intervals. Settling in "
        f"physics steps (median over the seeds that settled; 'never': past the episode).",
        "",
        *(
            [
                "Ablations: "
                + "; ".join(f"`{a}`: {ABLATIONS[a].description}" for a in summary["ablations"])
                + " (`gptd3/evaluation/ablations.py`).",
                "",
            ]
            if summary.get("ablations", ["paper"]) != ["paper"]
            else []
        ),
        *(
            [f"Models: `{summary['models_dvc'][: -len('.dvc')]}`, tracked by DVC (`{summary['models_dvc']}`).", ""]
            if summary.get("models_dvc")
            else []
        ),
        "| setting | start | settling step | 95 % CI | settled | IAE (m s) | 95 % CI |",
        "|---|---|---|---|---|---|---|",
    ]
    for s in summary["settings"]:
        for start, m in s["starts"].items():
            lines.append(
                f"| {s['label']} | {start} | {_num(m['settling_step_median'])} | {_ci(m['settling_step_ci95'])} | "
                f"{m['settled_fraction']:.0%} | {m['iae_median']:.3f} | {_ci(m['iae_ci95'], '{:.3f}')} |"
            )
    return lines


def _validation_lines(summary: dict) -> list[str]:
    """The table of the validation set's scores per setting (with the IQM where the summary has it)."""
    n = summary["settings"][0]["validation"]["episodes"]
    iqm = all("speed_iqm" in s["validation"] for s in summary["settings"])
    lines = [
        "",
        f"On the {n} scenarios of stage 03's validation set (circles both ways, lines, sines, near and far starts, "
        "GP posterior functions, randomised wheel gains and delays; the profile's set for every setting): the "
        "settled fraction over the feasible scenarios, its mean over seeds with a bootstrap 95 % interval"
        + (
            " over seeds, and over seeds and scenarios (stage 03's interval); rliable's interquartile mean of the "
            "speed score min(1, bound / settling step) (0 where a run never settles) with its stratified bootstrap "
            "interval."
            if iqm
            else "."
        ),
        "",
        "| setting | validation: settled (mean over seeds) | 95 % CI | per seed |"
        + (" 95 % CI, seeds x scenarios | speed IQM | 95 % CI |" if iqm else ""),
        "|---|---|---|---|" + ("---|---|---|" if iqm else ""),
    ]
    for s in summary["settings"]:
        v = s["validation"]
        per = ", ".join(f"{e['validation_settled_fraction']:.0%}" for e in s["per_seed"])
        lo, hi = v["settled_fraction_ci95"]
        row = f"| {s['label']} | {v['settled_fraction_mean']:.0%} | [{lo:.0%}, {hi:.0%}] | {per} |"
        if iqm:
            (a, b), (c, d) = v["settled_fraction_ci95_two_way"], v["speed_iqm_ci95"]
            row += f" [{a:.0%}, {b:.0%}] | {v['speed_iqm']:.2f} | [{c:.2f}, {d:.2f}] |"
        lines.append(row)
    if all(s.get("grids") for s in summary["settings"]):
        lines += [
            "",
            "On the start grid of each `evaluate.grid.plant_paths` path on the GP backend, over its feasible starts "
            "(as the evaluate stage counts them): the settled fraction, its mean over seeds with a bootstrap 95 % "
            "interval.",
            "",
            "| setting | path | settled (mean over seeds) | 95 % CI | per seed |",
            "|---|---|---|---|---|",
        ]
        for s in summary["settings"]:
            for path, g in s["grids"].items():
                lo, hi = g["settled_fraction_ci95"]
                per = ", ".join(f"{x:.0%}" for x in g["per_seed"])
                mean = g["settled_fraction_mean"]
                lines.append(f"| {s['label']} | {path} | {mean:.0%} | [{lo:.0%}, {hi:.0%}] | {per} |")
    return lines


def _plant_lines(summary: dict) -> list[str]:
    """The table of the true plant's test conditions per setting (``--plant``)."""
    lines = [
        "",
        "On the true plant, the evaluate stage's test conditions (`--plant`): both test starts, the start grid "
        "of each path of `evaluate.grid.plant_paths` and each robustness change (both starts). Reported to "
        "show where each setting stands; never a score to choose by (that is the validation above).",
        "",
        "| setting | condition | settled (mean over seeds) | 95 % CI | per seed |",
        "|---|---|---|---|---|",
    ]
    for s in summary["settings"]:
        for cond, v in s["plant"].items():
            per = ", ".join(f"{x:.0%}" for x in v["per_seed"])
            lo, hi = v["settled_fraction_ci95"]
            lines.append(f"| {s['label']} | {cond} | {v['settled_fraction_mean']:.0%} | [{lo:.0%}, {hi:.0%}] | {per} |")
    return lines
