"""Shared pieces of the figures: headless backend, colours, deterministic PNG writing, learning curves."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg", force=False)  # headless by default; notebooks still display inline

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from gptd3.io import atomic_path  # noqa: E402

ROBOT_COLORS = {
    "leader": "tab:blue",
    "follower_1": "tab:orange",
    "follower_2": "tab:green",
    "follower_3": "tab:red",
    "follower_4": "tab:purple",
}

CONTROLLER_COLORS = {
    "pid": "tab:orange",
    "kanayama": "tab:purple",
    "td3_1": "tab:green",
    "td3_1_nominal": "tab:olive",
    "td3_1_literal": "tab:cyan",
    "gptd3": "tab:red",
    "ddpg": "tab:brown",
    "td3": "tab:pink",
    "classical": "tab:gray",
}


def save_figure(fig: plt.Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write a PNG atomically, with no timestamp or version metadata so reruns give the same bytes."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None}, bbox_inches="tight")
    return path


def _family(name: str) -> str:
    head, _, tail = name.rpartition("_s")
    return head if head and tail.isdigit() else name


def _smooth(y: np.ndarray, w: int) -> np.ndarray:
    if len(y) < w or w <= 1:
        return y
    c = np.cumsum(np.insert(y, 0, 0.0))
    out = (c[w:] - c[:-w]) / w
    return np.concatenate([np.full(w - 1, np.nan), out])


def plot_learning_curves(
    groups: dict[str, dict[str, dict]],
    title: str,
    smooth: int = 10,
    colors: dict[str, str] | None = None,
    step_scale: float = 1.0,
    xlabel: str = "learning steps (control steps)",
) -> plt.Figure:
    """Episode return vs learning steps: per group the median over seeds with a min-max band.

    Args:
        groups: label -> {run name -> curve dict with ``steps`` and ``episode_return``}.
        colors: label -> colour (default: a fixed palette in order).
        step_scale: The x axis shows ``steps * step_scale`` (e.g. 1/4 to count formation steps, not
            the four followers' transitions).
        xlabel: Axis label.
    """
    fig, ax = plt.subplots(figsize=(8, 4.5))
    palette = ["tab:green", "tab:red", "tab:brown", "tab:pink", "tab:olive", "tab:cyan"]
    for gi, (label, curves) in enumerate(groups.items()):
        curves = [c for c in curves.values() if len(c["steps"])]
        if not curves:
            continue
        grid = np.linspace(max(min(c["steps"][0] for c in curves), 1), min(c["steps"][-1] for c in curves), 200)
        ys = np.stack(
            [np.interp(grid, c["steps"], _smooth(np.asarray(c["episode_return"], float), smooth)) for c in curves]
        )
        color = (colors or {}).get(label, palette[gi % len(palette)])
        x = grid * step_scale
        ax.fill_between(x, np.nanmin(ys, 0), np.nanmax(ys, 0), color=color, alpha=0.2, lw=0)
        ax.plot(x, np.nanmedian(ys, 0), color=color, label=f"{label}: median of {len(curves)} seeds, min-max band")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"episode return (moving mean of {smooth})")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
