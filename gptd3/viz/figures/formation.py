"""Figures of stage 04: paper Figs. 8 and 9 analogues."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from gptd3.core.config import FormationConfig
from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure


def plot_fig8(metrics: dict, backend: str = "gp") -> Figure:
    """Paper Fig. 8 analogue: total reward per follower, TD3_1 alone vs TD3_1 + TD3_2, with seed spread."""
    t1, g = metrics["td3_1"][backend]["per_follower"], metrics["gptd3"][backend]["per_follower"]
    names = list(t1)
    x = np.arange(len(names))
    fig = new_figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for off, (label, per, color) in enumerate(
        [("TD3_1", t1, palette.color_of("td3_1")), ("TD3_1 + TD3_2", g, palette.color_of("gptd3"))]
    ):
        runs = np.array([per[a]["total_reward_runs"] for a in names])  # (N, seeds)
        med = np.median(runs, axis=1)
        ax.bar(
            x + (off - 0.5) * 0.38,
            med,
            0.36,
            color=color,
            edgecolor="k",
            lw=0.5,
            label=f"{label} (median of {runs.shape[1]} seeds)",
        )
        for i in range(len(names)):
            ax.plot(np.full(runs.shape[1], x[i] + (off - 0.5) * 0.38), runs[i], "k.", ms=4)
    imp = metrics["improvement"].get(backend, {})
    if imp:
        lo, hi = imp["total_reward_delta_ci95"]
        ax.set_title(
            f"{backend} backend: total reward gain {imp['total_reward_delta_median']:+.2f} "
            f"(95% CI {lo:+.2f} .. {hi:+.2f}; paper +20.93)"
        )
    ax.set_xticks(x, names)
    ax.set_ylabel("total reward of the episode")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig


def plot_fig9(rows: list[dict], formation: FormationConfig, steps: tuple[int, ...] = (240, 960, 1920, 2600)) -> Figure:
    """Paper Fig. 9 analogue: the formation at a few steps, TD3_1 alone vs GPTD3 (first seed, GP backend)."""
    pick = {}
    for r in rows:
        if r["backend"] == "gp" and r["episode"] == 0 and r["method"] in ("td3_1", "gptd3"):
            pick.setdefault(r["method"], r)
    fig = new_figure(figsize=(3.6 * len(steps), 3.6 * len(pick)))
    axes = fig.subplots(len(pick), len(steps), squeeze=False)
    names = list(formation.slots_m)
    for i, (method, r) in enumerate(pick.items()):
        tr = r["trace"]
        for j, k in enumerate(steps):
            ax = axes[i, j]
            ax.plot(tr["leader"][:, 0], tr["leader"][:, 1], color="0.8", lw=1)
            ax.plot(*tr["leader"][k], "o", color=palette.color_of("leader"), ms=8, label="leader")
            pts = tr["pose"][k, :, :2]
            for a in range(len(names)):
                for b in range(a + 1, len(names)):
                    ax.plot(*np.stack([pts[a], pts[b]]).T, color="tab:orange", lw=0.8, alpha=0.7)
                ax.plot(*tr["target"][k, a], "x", color="k", ms=6)
                ax.plot(*pts[a], "o", color=palette.color_of(names[a]), ms=6, label=names[a])
                ax.plot(
                    tr["pose"][max(0, k - 200) : k + 1, a, 0],
                    tr["pose"][max(0, k - 200) : k + 1, a, 1],
                    color=palette.color_of(names[a]),
                    lw=0.8,
                )
            pts_all = np.vstack([tr["leader"][k][None], tr["target"][k], pts])
            c = (pts_all.min(0) + pts_all.max(0)) / 2
            half = max(0.5, 0.55 * float(np.max(pts_all.max(0) - pts_all.min(0))) + 0.05)
            ax.set_xlim(c[0] - half, c[0] + half)
            ax.set_ylim(c[1] - half, c[1] + half)
            ax.set_aspect("equal")
            ax.set_title(f"{method} ({r['run']}), k = {k}\nmean e_c {tr['e_c'][k].mean():.3f} m", fontsize=9)
            if i == 0 and j == 0:
                ax.legend(fontsize=6, loc="lower left")
    fig.suptitle("Formation snapshots (x: slot targets; orange: links between followers)")
    fig.tight_layout()
    return fig
