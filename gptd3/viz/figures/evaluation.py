"""Figures of stage 05: generalisation heat maps, robustness curves, the value of the GP model.

Which controllers and methods appear is read from the metrics (their keys), never listed here.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from gptd3.robot.scenario import STARTS
from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure


def plot_generalisation(gen: dict, path_xy: dict[str, np.ndarray] | None = None) -> Figure:
    """Heat maps of the settled fraction over the start grid: rows = leader paths on the GP backend, then
    the paths also driven on the true plant; columns = controllers.

    Args:
        gen: The ``generalisation`` section of evaluate.json.
        path_xy: Optional leader path positions by path name, drawn over the maps.
    """
    meta = gen["grid"]
    plant = gen.get("plant", {"paths": {}})
    rows = [(p, p, per) for p, per in gen["paths"].items()]
    rows += [(p, f"{p} ({plant['backend']})", per) for p, per in plant["paths"].items()]
    fams = list(rows[0][2])
    fig = new_figure(figsize=(3.8 * len(fams), 3.5 * len(rows)), layout="constrained")
    axes = fig.subplots(len(rows), len(fams), squeeze=False)
    ext = [meta["x_m"][0], meta["x_m"][1], meta["y_m"][0], meta["y_m"][1]]
    half = (ext[1] - ext[0]) / (2 * (meta["n"] - 1))
    box = [ext[0] - half, ext[1] + half, ext[2] - half, ext[3] + half]
    im = None
    for i, (path, label, per) in enumerate(rows):
        for j, fam in enumerate(fams):
            ax, d = axes[i, j], per[fam]
            im = ax.imshow(
                np.array(d["grid_settled_fraction"], dtype=float),
                origin="lower",
                vmin=0,
                vmax=1,
                cmap="viridis",
                extent=box,
            )
            med = "never" if d["settling_step_median"] is None else int(d["settling_step_median"])
            ax.set_title(f"{label} · {fam}: {d['settled_fraction']:.0%} settled\nmedian step {med}", fontsize=9)
            if path_xy is not None and path in path_xy:
                ax.plot(path_xy[path][:, 0], path_xy[path][:, 1], color="w", lw=1.2, alpha=0.9)
                ax.plot(*path_xy[path][0], "w*", ms=9)
                ax.set_xlim(box[0], box[1])
                ax.set_ylim(box[2], box[3])
            ax.set_xlabel("start x (m)")
            if j == 0:
                ax.set_ylabel(f"{label}\nstart y (m)")
    fig.colorbar(im, ax=axes, shrink=0.6, label="settled fraction (headings × seeds × noise runs)")
    where = "GP backend" + (f"; last rows on the true plant ({plant['backend']})" if plant["paths"] else "")
    fig.suptitle(f"Generalisation over {meta['n_starts']} start poses ({where})")
    return fig


def _settled_both(entry: dict) -> float:
    return float(np.mean([entry[s]["settled_fraction"] for s in STARTS]))


def _bars(ax, labels: list[str], groups: dict[str, list[float]], ylabel: str) -> None:
    x = np.arange(len(labels))
    w = 0.8 / len(groups)
    for o, (name, ys) in enumerate(groups.items()):
        ax.bar(x + (o - (len(groups) - 1) / 2) * w, ys, w * 0.95, color=palette.color_of(name), label=name)
    ax.set_xticks(x, labels)
    ax.set_ylabel(ylabel)
    ax.legend(fontsize=8)


def plot_robustness(rob: dict) -> Figure:
    """Stage-1 settled fraction and stage-2 mean e_c against sensor noise (left) and under each physical
    change of the plant and the hardest combination (right)."""
    fig = new_figure(figsize=(16, 8))
    axes = fig.subplots(2, 2, gridspec_kw={"width_ratios": [1, 2.2]})
    cond = rob["conditions"]
    s1, s2 = rob["stage1"], rob["stage2"]
    noise0 = f"{cond['noise_fracs'][0]:g}"
    fams = list(s1["noise"][noise0])
    meths = [m for m in s2["noise"][noise0] if m != "improvement"]
    xs = cond["noise_fracs"]
    ax, ax2 = axes[0, 0], axes[1, 0]
    for fam in fams:
        ys = [_settled_both(s1["noise"][f"{x:g}"][fam]) for x in xs]
        ax.plot(xs, ys, "o-", color=palette.color_of(fam), label=fam)
    ax.set(xlabel="speed-noise std (fraction of value)", ylabel="stage 1: settled fraction (both starts)")
    ax.set_ylim(-0.05, 1.05)
    ax.legend(fontsize=8)
    for m in meths:
        ax2.plot(xs, [s2["noise"][f"{x:g}"][m]["mean_e_c"] for x in xs], "o-", color=palette.color_of(m), label=m)
    ax2.set(xlabel="speed-noise std (fraction of value)", ylabel="stage 2: mean e_c (m)")
    ax2.legend(fontsize=8)
    nominal = f"{cond['noise_fracs'][1 if len(cond['noise_fracs']) > 1 else 0]:g}"
    picks = [("noise", nominal)] + [("change", c) for c in cond["changes"]] + [("hardest", "hardest")]
    labels = ["nominal"] + [c.replace("_", "\n", 1) for c in cond["changes"]] + ["hardest"]
    _bars(
        axes[0, 1],
        labels,
        {f: [_settled_both(s1[a][b][f]) for a, b in picks] for f in fams},
        "stage 1: settled fraction",
    )
    _bars(axes[1, 1], labels, {m: [s2[a][b][m]["mean_e_c"] for a, b in picks] for m in meths}, "stage 2: mean e_c (m)")
    fig.suptitle(
        f"Robustness on the true plant ({cond['plant']}; policies trained in the GP models only; "
        "settling with the dwell)"
    )
    fig.tight_layout()
    return fig


def plot_gp_value(abl: dict) -> Figure:
    """Settled fraction and IAE of the TD3_1 variants (GP-trained, nominal-trained, literal reward)."""
    fig = new_figure(figsize=(12, 4.2))
    axes = fig.subplots(1, 2)
    keys = [(s, b) for s in STARTS for b in ("gp", "plant")]
    labels = [f"{s}\n{b}" for s, b in keys]
    _bars(axes[0], labels, {f: [abl[f][s][b]["settled_fraction"] for s, b in keys] for f in abl}, "settled fraction")
    _bars(axes[1], labels, {f: [abl[f][s][b]["iae_median"] for s, b in keys] for f in abl}, "IAE median (m·s)")
    axes[1].set_yscale("log")
    fig.suptitle("TD3_1 trained in the GP models vs in the nominal model vs with the literal reward")
    fig.tight_layout()
    return fig
