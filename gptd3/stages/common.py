"""Shared pieces of the stage entry points: the result a notebook displays and small I/O helpers."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pandas as pd

from gptd3.io import atomic_path, read_json
from gptd3.paths import Paths


@dataclass
class StageResult:
    """What a stage hands back to its notebook: headline numbers, tables and figures to display."""

    metrics: dict[str, Any]
    tables: dict[str, pd.DataFrame] = field(default_factory=dict)
    figures: dict[str, plt.Figure] = field(default_factory=dict)
    wall_seconds: float = 0.0


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """Write a table atomically."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")


def read_csv(path: Path, stage: str) -> pd.DataFrame:
    """Read a table a previous stage wrote, naming that stage if the file is missing."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not found (run the {stage} stage first: `dvc repro {stage}`)")
    return pd.read_csv(path)


def write_curves_csv(curves: dict[str, dict], path: Path) -> None:
    """Learning curves side by side (one column per run, one row per episode) for ``dvc plots``.

    Runs of one stage have fixed-length episodes, so episode i ends at the same learning step in every run.
    """
    n = min(len(c["episode_return"]) for c in curves.values())
    first = next(iter(curves.values()))
    df = pd.DataFrame({"step": first["steps"][:n], **{name: c["episode_return"][:n] for name, c in curves.items()}})
    write_csv(df, path)


def read_metrics(paths: Paths, name: str) -> dict[str, Any]:
    """A committed metrics file, e.g. ``read_metrics(paths, "gp")``."""
    return read_json(paths.metric(name))
