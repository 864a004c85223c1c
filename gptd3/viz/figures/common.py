"""Shared pieces of the figures: new figures, deterministic PNG writing, learning curves.

Figures are built as plain :class:`matplotlib.figure.Figure` objects, outside pyplot: the library never
picks a backend (headless runs get Agg from matplotlib itself; a notebook shows them inline when a cell
displays them), never shows a figure behind a cell's back, and leaves no figure open.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from gptd3.core.io import atomic_path
from gptd3.viz import palette


def new_figure(**kw) -> Figure:
    """A figure outside pyplot's state (see the module docstring); ``kw`` go to :class:`Figure`."""
    return Figure(**kw)


def save_figure(fig: Figure, path: str | Path, dpi: int = 110) -> Path:
    """Write a PNG atomically, with no timestamp or version metadata so reruns give the same bytes."""
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, format="png", metadata={"Software": None}, bbox_inches="tight")
    return path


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
) -> Figure:
    """Episode return vs learning steps: per group the median over seeds with a min-max band.

    Args:
        groups: label -> {run name -> curve dict with ``steps`` and ``episode_return``}.
        colors: label -> colour (default: the palette's colour of the label).
        step_scale: The x axis shows ``steps * step_scale`` (e.g. 1/4 to count formation steps, not
            the four followers' transitions).
        xlabel: Axis label.
    """
    fig = new_figure(figsize=(8, 4.5))
    ax = fig.subplots()
    for label, curves in groups.items():
        curves = [c for c in curves.values() if len(c["steps"])]
        if not curves:
            continue
        grid = np.linspace(max(min(c["steps"][0] for c in curves), 1), min(c["steps"][-1] for c in curves), 200)
        ys = np.stack(
            [np.interp(grid, c["steps"], _smooth(np.asarray(c["episode_return"], float), smooth)) for c in curves]
        )
        color = (colors or {}).get(label) or palette.color_of(label)
        x = grid * step_scale
        ax.fill_between(x, np.nanmin(ys, 0), np.nanmax(ys, 0), color=color, alpha=0.2, lw=0)
        ax.plot(x, np.nanmedian(ys, 0), color=color, label=f"{label}: median of {len(curves)} seeds, min-max band")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(f"episode return (moving mean of {smooth})")
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
