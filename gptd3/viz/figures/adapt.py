"""Figure of stage 06: how much new data a changed robot needs (data efficiency of the adaptation)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure


def plot_data_efficiency(metrics: dict) -> Figure:
    """Per changed robot (rows): settled fraction (with its interval over seeds) and median settling step
    against the number N of new samples, one line per controller and fine-tuning budget M (pooled over
    both test starts and the extra paths), and the refitted GP's held-out error against N.

    Controllers that do not change with N (the un-adapted TD3_1, Kanayama) are drawn flat at their value.
    """
    ns = [int(n) for n in metrics["new_samples"]]
    changes = list(metrics["controllers"])
    fig = new_figure(figsize=(13, 3.2 * len(changes)), layout="constrained")
    axes = fig.subplots(len(changes), 3, squeeze=False)
    for i, label in enumerate(changes):
        per_f = metrics["controllers"][label]
        for fam, per_n in per_f.items():
            xs = [n for n in ns if str(n) in per_n]
            flat = xs == [0]
            xs = ns if flat else xs
            pick = [per_n["0" if flat else str(n)]["all"] for n in xs]
            adapted = fam.startswith("td3_1_m")
            color = palette.color_of("td3_1" if adapted else fam)
            style = "--" if flat else "-"
            marker = "s" if adapted else "o"
            alpha = 1.0 if not adapted else 0.5 + 0.5 * (fam == f"td3_1_m{max(metrics['finetune_steps'])}")
            frac = [p["settled_fraction"] for p in pick]
            ax = axes[i, 0]
            ax.plot(xs, frac, style, marker=marker, color=color, alpha=alpha, label=fam)
            lo = [p["settled_fraction_ci95"][0] for p in pick]
            hi = [p["settled_fraction_ci95"][1] for p in pick]
            ax.fill_between(xs, lo, hi, color=color, alpha=0.12)
            med = [np.nan if p["settling_step_median"] is None else p["settling_step_median"] for p in pick]
            axes[i, 1].plot(xs, med, style, marker=marker, color=color, alpha=alpha, label=fam)
        axes[i, 0].set_ylim(-0.05, 1.05)
        axes[i, 0].set_ylabel(f"{label}\nsettled fraction")
        axes[i, 1].set_ylabel("median settling step")
        gp = metrics["gp"][label]
        score = [gp["old"]["score"]] + [
            gp["budgets"][str(n)]["errors"][gp["budgets"][str(n)]["chosen"]]["score"] for n in ns if n
        ]
        axes[i, 2].plot(ns, score, "k-o", label="refitted GP")
        reference = metrics["gp_unchanged"]["score"]
        axes[i, 2].axhline(reference, color="0.5", ls=":", label="old GP on the unchanged robot")
        axes[i, 2].set_ylabel("GP held-out error\n(Σ RMSE / output spread)")
        for ax in axes[i]:
            ax.set_xlabel("new samples N")
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8, loc="lower right")
    axes[0, 2].legend(fontsize=8)
    fig.suptitle(
        f"Adapting to a changed {metrics['robot']}: {len(metrics['seeds'])} TD3_1 seeds, true plant, "
        f"dwell settling ({metrics['profile']} profile)"
    )
    return fig
