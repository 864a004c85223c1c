"""Figures of stage 05: generalisation heat maps, robustness curves, the value of the GP model."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from gptd3.figures.common import CONTROLLER_COLORS


def plot_generalisation(gen: dict, path_xy: dict[str, np.ndarray] | None = None) -> plt.Figure:
    """Heat maps of the settled fraction over the start grid: rows = leader paths, columns = controllers.

    Args:
        gen: The ``generalisation`` section of evaluate.json.
        path_xy: Optional leader path positions by path name, drawn over the maps.
    """
    meta, per_path = gen["grid"], gen["paths"]
    fams = ["pid", "kanayama", "td3_1"]
    fig, axes = plt.subplots(
        len(per_path), len(fams), figsize=(3.8 * len(fams), 3.5 * len(per_path)), squeeze=False, layout="constrained"
    )
    ext = [meta["x_m"][0], meta["x_m"][1], meta["y_m"][0], meta["y_m"][1]]
    im = None
    for i, (path, per) in enumerate(per_path.items()):
        for j, fam in enumerate(fams):
            ax = axes[i, j]
            d = per[fam]
            grid = np.asarray(d["grid_settled_fraction"])
            half = (ext[1] - ext[0]) / (2 * (meta["n"] - 1))
            im = ax.imshow(
                grid,
                origin="lower",
                vmin=0,
                vmax=1,
                cmap="viridis",
                extent=[ext[0] - half, ext[1] + half, ext[2] - half, ext[3] + half],
            )
            ax.set_title(
                f"{path} · {fam}: {d['settled_fraction']:.0%} settled\n"
                f"median step {('never' if d['settling_step_median'] is None else int(d['settling_step_median']))}",
                fontsize=9,
            )
            if path_xy is not None and path in path_xy:
                ax.plot(path_xy[path][:, 0], path_xy[path][:, 1], color="w", lw=1.2, alpha=0.9)
                ax.plot(*path_xy[path][0], "w*", ms=9)
                ax.set_xlim(ext[0] - half, ext[1] + half)
                ax.set_ylim(ext[2] - half, ext[3] + half)
            ax.set_xlabel("start x (m)")
            if j == 0:
                ax.set_ylabel(f"{path}\nstart y (m)")
    fig.colorbar(im, ax=axes, shrink=0.6, label="settled fraction (headings × seeds)")
    fig.suptitle(f"Generalisation over {meta['n_starts']} start poses (GP backend)")
    return fig


def plot_robustness(rob: dict) -> plt.Figure:
    """Stage-1 settled fraction and stage-2 mean e_c against sensor noise and actuator gain loss."""
    fig, axes = plt.subplots(2, 3, figsize=(15, 8))
    cond = rob["conditions"]
    for col, (sweep, xs, xlabel) in enumerate(
        [
            ("noise", cond["noise_fracs"], "speed-noise std (fraction of value)"),
            ("gain", cond["gain_scales"], "wheel gain factor"),
        ]
    ):
        ax = axes[0, col]
        for fam in ("pid", "kanayama", "td3_1"):
            ys = [
                np.mean([rob["stage1"][sweep][f"{x:g}"][fam][s]["settled_fraction"] for s in ("origin", "untrained")])
                for x in xs
            ]
            ax.plot(xs, ys, "o-", color=CONTROLLER_COLORS[fam], label=fam)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("stage 1: settled fraction (both starts)")
        ax.set_ylim(-0.05, 1.05)
        ax.legend(fontsize=8)
        ax = axes[1, col]
        for m in ("td3_1", "gptd3", "classical"):
            ys = [rob["stage2"][sweep][f"{x:g}"][m]["mean_e_c"] for x in xs]
            ax.plot(xs, ys, "o-", color=CONTROLLER_COLORS[m], label=m)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("stage 2: mean e_c (m)")
        ax.legend(fontsize=8)
        if sweep == "gain":
            axes[0, col].invert_xaxis()
            ax.invert_xaxis()
    labels = ["nominal", "mismatch", "hardest"]
    picks = [
        rob["stage1"]["noise"][f"{cond['noise_fracs'][1]:g}"]
        if len(cond["noise_fracs"]) > 1
        else rob["stage1"]["noise"][f"{cond['noise_fracs'][0]:g}"],
        rob["stage1"]["mismatch"]["swapped"],
        rob["stage1"]["hardest"]["hardest"],
    ]
    ax = axes[0, 2]
    x = np.arange(len(labels))
    for o, fam in enumerate(("pid", "kanayama", "td3_1")):
        ax.bar(
            x + (o - 1) * 0.27,
            [np.mean([p[fam][s]["settled_fraction"] for s in ("origin", "untrained")]) for p in picks],
            0.25,
            color=CONTROLLER_COLORS[fam],
            label=fam,
        )
    ax.set_xticks(x, labels)
    ax.set_ylabel("stage 1: settled fraction")
    ax.legend(fontsize=8)
    ax = axes[1, 2]
    picks2 = [
        rob["stage2"]["noise"][f"{cond['noise_fracs'][1]:g}"]
        if len(cond["noise_fracs"]) > 1
        else rob["stage2"]["noise"][f"{cond['noise_fracs'][0]:g}"],
        rob["stage2"]["mismatch"]["swapped"],
        rob["stage2"]["hardest"]["hardest"],
    ]
    for o, m in enumerate(("td3_1", "gptd3", "classical")):
        ax.bar(x + (o - 1) * 0.27, [p[m]["mean_e_c"] for p in picks2], 0.25, color=CONTROLLER_COLORS[m], label=m)
    ax.set_xticks(x, labels)
    ax.set_ylabel("stage 2: mean e_c (m)")
    ax.legend(fontsize=8)
    fig.suptitle("Robustness on the true plant (TD3_1 / TD3_2 trained in the GP models only)")
    fig.tight_layout()
    return fig


def plot_gp_value(abl: dict) -> plt.Figure:
    """Settled fraction and IAE of the TD3_1 variants (GP-trained, nominal-trained, literal reward)."""
    fams = list(abl)
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    keys = [(s, b) for s in ("origin", "untrained") for b in ("gp", "plant")]
    x = np.arange(len(keys))
    w = 0.8 / len(fams)
    for i, fam in enumerate(fams):
        c = CONTROLLER_COLORS.get(fam, None)
        axes[0].bar(
            x + (i - (len(fams) - 1) / 2) * w,
            [abl[fam][s][b]["settled_fraction"] for s, b in keys],
            w,
            label=fam,
            color=c,
        )
        axes[1].bar(
            x + (i - (len(fams) - 1) / 2) * w, [abl[fam][s][b]["iae_median"] for s, b in keys], w, label=fam, color=c
        )
    for ax, lab in zip(axes, ("settled fraction", "IAE median (m·s)"), strict=True):
        ax.set_xticks(x, [f"{s}\n{b}" for s, b in keys])
        ax.set_ylabel(lab)
        ax.legend(fontsize=8)
    axes[1].set_yscale("log")
    fig.suptitle("TD3_1 trained in the GP models vs in the nominal model vs with the literal reward")
    fig.tight_layout()
    return fig
