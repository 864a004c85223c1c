"""Figures of stage 03: paper Fig. 7 analogue."""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np

from gptd3.figures.common import CONTROLLER_COLORS, _family
from gptd3.scenario import stage1_target


def plot_fig7(rows: list[dict], cfg, bounds: dict[str, int], backend: str = "gp") -> plt.Figure:
    """Paper Fig. 7 analogue: paths (top) and position error (bottom) from both test starts.

    TD3_1 seeds are drawn thin, with their median error bold; PID and Kanayama are one run each
    (the first noise realisation on the plant backend).
    """
    starts = list(dict.fromkeys(r["start"] for r in rows))
    leader = stage1_target(cfg)
    dt = cfg.scenario.dt_s
    tol = cfg.scenario.settle_tol_m
    fig, axes = plt.subplots(2, len(starts), figsize=(6.2 * len(starts), 10), squeeze=False)
    for j, start in enumerate(starts):
        sel = [r for r in rows if r["start"] == start and r["backend"] == backend and r["episode"] == 0]
        ax = axes[0, j]
        ax.plot(leader.pos[:, 0], leader.pos[:, 1], color="tab:blue", lw=2, label="leader / target")
        fams: dict[str, list[dict]] = {}
        for r in sel:
            fams.setdefault(_family(r["controller"]), []).append(r)
        for fam, rs in fams.items():
            c = CONTROLLER_COLORS.get(fam, "k")
            for i, r in enumerate(rs):
                p = r["trace"]["pose"]
                ax.plot(
                    p[:, 0],
                    p[:, 1],
                    color=c,
                    lw=1.0 if len(rs) > 1 else 1.6,
                    alpha=0.6 if len(rs) > 1 else 1,
                    label=f"{fam} ({len(rs)} seeds)" if i == 0 and len(rs) > 1 else (fam if i == 0 else None),
                )
            ax.plot(*rs[0]["trace"]["pose"][0, :2], "ko", ms=5)
        ax.set_aspect("equal")
        ax.set_title(f"start {start} {tuple(cfg.scenario.starts[start][:2])}, {backend} backend")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.legend(fontsize=8, loc="upper left")
        ax = axes[1, j]
        for fam, rs in fams.items():
            c = CONTROLLER_COLORS.get(fam, "k")
            e = np.stack([r["trace"]["e_d"] for r in rs])
            k = np.arange(e.shape[1])
            if len(rs) > 1:
                ax.fill_between(k, e.min(0), e.max(0), color=c, alpha=0.2, lw=0)
            steps = [r["settling_step"] for r in rs]
            settled = [s for s in steps if s is not None]
            lab = f"{fam}: settles {'never' if not settled else f'at {int(np.median(settled))}'}"
            if len(rs) > 1:
                lab += f" (median of {len(settled)}/{len(rs)} settled seeds)"
            ax.plot(k, np.median(e, 0), color=c, lw=1.5, label=lab)
        ax.axhline(tol, color="k", ls="--", lw=0.8)
        ax.axvline(bounds[start], color="tab:blue", ls=":", lw=1, label=f"physical bound k = {bounds[start]}")
        ax.set_yscale("log")
        ax.set_ylim(1e-3, 3)
        ax.set_xlabel(f"physics step k (dt = {dt:g} s)")
        ax.set_ylabel("position error e_d (m)")
        ax.legend(fontsize=8)
    fig.suptitle(f"Stage 1 tracking on the {backend} backend (paper Fig. 7 analogue; dashed: {tol:g} m tolerance)")
    fig.tight_layout()
    return fig
