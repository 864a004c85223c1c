"""Shared pieces of the stage entry points: the result a notebook displays and small table I/O."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from gptd3.figures.common import save_figure
from gptd3.io import atomic_path
from gptd3.paths import Paths


@dataclass
class StageResult:
    """What a stage hands back to its notebook.

    Attributes:
        metrics: What the stage wrote to its metrics file.
        tables: Tables to display.
        figures: The figures it saved, by name.
        wall_seconds: The stage's own wall time.
        episodes: The evaluated episodes, one dict each with its metrics and, where kept, its ``trace``
            arrays (poses, targets, errors, rewards): what a notebook needs to look deeper.
        policies: What was evaluated, loaded: ``{family or method: {run name: controller or policy}}``.
    """

    metrics: dict[str, Any]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, Figure] = field(default_factory=dict)
    wall_seconds: float = 0.0
    episodes: list[dict] = field(default_factory=list)
    policies: dict[str, Any] = field(default_factory=dict)


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """Write a table atomically."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")


def read_csv(paths: Paths, path: Path, stage: str) -> pd.DataFrame:
    """Read a table a previous stage wrote, naming the command that makes it if it is missing."""
    return pd.read_csv(paths.require(path, stage))


def write_curves_csv(curves: dict[str, dict], path: Path) -> None:
    """Learning curves side by side (one column per run, one row per episode) for ``dvc plots``.

    Runs of one stage have fixed-length episodes, so episode i ends at the same learning step in every run.
    """
    n = min(len(c["episode_return"]) for c in curves.values())
    first = next(iter(curves.values()))
    df = pd.DataFrame({"step": first["steps"][:n], **{name: c["episode_return"][:n] for name, c in curves.items()}})
    write_csv(df, path)


def save_figures(figures: dict[str, Figure], paths: Paths) -> None:
    """Every figure as ``reports/figures/<name>.png``."""
    for name, fig in figures.items():
        save_figure(fig, paths.figure(name))


def summary_table(summary: dict, families: list[str]) -> pd.DataFrame:
    """``{family: {start: {backend: stats}}}`` as one row per (family, start, backend)."""
    return pd.DataFrame(
        [
            {
                "controller": fam,
                "start": st,
                "backend": be,
                **{k: v for k, v in d.items() if k not in ("runs", "settling_steps", "no_dwell")},
            }
            for fam in families
            for st, per_b in summary[fam].items()
            for be, d in per_b.items()
        ]
    )
