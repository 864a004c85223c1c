"""Figures of stage 03: paper Fig. 7 analogue."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from gptd3.core.config import ScenarioConfig
from gptd3.robot.scenario import stage1_target
from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure


def plot_fig7(rows: list[dict], scenario: ScenarioConfig, bounds: dict[str, int], backend: str = "gp") -> Figure:
    """Paper Fig. 7 analogue: paths (top) and position error (bottom) from both test starts.

    Seeds of a learned family are drawn thin with their median error bold; baselines are one run each
    (the first noise realisation on the plant backend). Settling uses the dwell definition.
    """
    starts = list(dict.fromkeys(r["start"] for r in rows))
    leader = stage1_target(scenario)
    sc = scenario
    fig = new_figure(figsize=(6.2 * len(starts), 10))
    axes = fig.subplots(2, len(starts), squeeze=False)
    for j, start in enumerate(starts):
        sel = [r for r in rows if r["start"] == start and r["backend"] == backend and r["episode"] == 0]
        fams: dict[str, list[dict]] = {}
        for r in sel:
            fams.setdefault(r["family"], []).append(r)
        _plot_paths(axes[0, j], leader, fams, f"start {start} {tuple(sc.starts[start][:2])}, {backend} backend")
        _plot_errors(axes[1, j], fams, sc, bounds[start])
    fig.suptitle(
        f"Stage 1 tracking on the {backend} backend (paper Fig. 7 analogue; dashed: {sc.settle_tol_m:g} m "
        f"tolerance, held for at least {sc.settle_dwell_s:g} s)"
    )
    fig.tight_layout()
    return fig


def _plot_paths(ax, leader, fams: dict[str, list[dict]], title: str) -> None:
    """The leader path and every run's path of each family from one start (thin when several seeds)."""
    ax.plot(leader.pos[:, 0], leader.pos[:, 1], color=palette.color_of("leader"), lw=2, label="leader / target")
    for fam, rs in fams.items():
        c = palette.color_of(fam)
        for i, r in enumerate(rs):
            p = r["trace"]["pose"]
            label = (f"{fam} ({len(rs)} seeds)" if len(rs) > 1 else fam) if i == 0 else None
            ax.plot(
                p[:, 0],
                p[:, 1],
                color=c,
                lw=1.0 if len(rs) > 1 else 1.6,
                alpha=0.6 if len(rs) > 1 else 1,
                label=label,
            )
        ax.plot(*rs[0]["trace"]["pose"][0, :2], "ko", ms=5)
    ax.set_aspect("equal")
    ax.set_title(title)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.legend(fontsize=8, loc="upper left")


def _plot_errors(ax, fams: dict[str, list[dict]], sc, bound: int) -> None:
    """Each family's median position error (its seeds' range shaded) from one start, with the tolerance,
    the physical settling bound and the too-late-to-settle tail."""
    for fam, rs in fams.items():
        c = palette.color_of(fam)
        e = np.stack([r["trace"]["e_d"] for r in rs])
        k = np.arange(e.shape[1])
        if len(rs) > 1:
            ax.fill_between(k, e.min(0), e.max(0), color=c, alpha=0.2, lw=0)
        settled = [s for s in (r["settling_step"] for r in rs) if s is not None]
        lab = f"{fam}: settles {'never' if not settled else f'at {int(np.median(settled))}'}"
        if len(rs) > 1:
            lab += f" (median of {len(settled)}/{len(rs)} settled seeds)"
        ax.plot(k, np.median(e, 0), color=c, lw=1.5, label=lab)
    ax.axhline(sc.settle_tol_m, color="k", ls="--", lw=0.8)
    ax.axvline(bound, color=palette.color_of("leader"), ls=":", lw=1, label=f"physical bound k = {bound}")
    ax.axvspan(
        sc.episode_steps - sc.settle_dwell_steps,
        sc.episode_steps,
        color="0.9",
        lw=0,
        label=f"last {sc.settle_dwell_s:g} s: too late to settle (dwell)",
    )
    ax.set_yscale("log")
    ax.set_ylim(1e-3, 3)
    ax.set_xlabel(f"physics step k (dt = {sc.dt_s:g} s)")
    ax.set_ylabel("position error e_d (m)")
    ax.legend(fontsize=8)
