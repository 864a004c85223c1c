"""The first cell of every notebook: find the repository, load the configuration, pick the root to work in.

Wherever the kernel starts (``notebooks/``, ``scratch/notebooks/``, the repository root), ``setup`` finds
the repository by walking up to its ``dvc.yaml``. Interactive work defaults to the git-ignored scratch
workspace ``scratch/``; only the pipeline's stage runner (``dvc repro``) writes into the repository's
``data/``, ``models/`` and ``reports/``, so exploring can never overwrite the committed results.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path
from typing import Any

import pandas as pd

from gptd3.core.config import Config, load_config
from gptd3.core.paths import PIPELINE_ENV, Paths, find_repo, scratch_root

NEVER = "never"
"""How a table shows the settling step of a run that never settles (None in the metrics JSON)."""
NOT_APPLICABLE = "—"
"""How a table shows any other missing value (a statistic of no runs, a seed a variant did not train)."""


class WorkspaceError(RuntimeError):
    """A notebook was pointed at a root it must not write to."""


def resolve_params(params_path: str | os.PathLike | None) -> Path:
    """``None`` -> the repository's params.yaml; a relative path is taken from the working directory if it
    exists there, else from the repository root."""
    if params_path is None:
        return find_repo() / "params.yaml"
    p = Path(params_path)
    return p if p.is_absolute() or p.exists() else find_repo() / p


def resolve_root(root: str | os.PathLike | None) -> Paths:
    """``None`` -> the scratch workspace; the repository itself only under the stage runner."""
    paths = Paths(scratch_root() if root is None else Path(root))
    if paths.kind == "repo" and not os.environ.get(PIPELINE_ENV):
        raise WorkspaceError(
            f"root {paths.root}: this is the repository, whose data/, models/ and reports/ are the committed "
            "results; rewrite them with `dvc repro <stage>`, or leave root = None to work in scratch/"
        )
    return paths


def inline_figures() -> None:
    """In a Jupyter kernel, display matplotlib figures returned by a cell as PNG images.

    The library builds plain :class:`~matplotlib.figure.Figure` objects outside pyplot and never picks a
    backend; this registers only IPython's display formatter for them (a no-op outside a kernel).
    """
    try:  # optional: IPython exists only where Jupyter is installed; outside it this is a no-op
        from IPython import get_ipython
    except ImportError:
        return
    ip = get_ipython()
    if ip is None or not hasattr(ip, "kernel"):
        return
    from IPython.core.pylabtools import select_figure_formats  # optional: as IPython above

    select_figure_formats(ip, {"png"})


def setup(
    params_path: str | os.PathLike | None = None, profile: str = "smoke", root: str | os.PathLike | None = None
) -> tuple[Config, Paths]:
    """Load the configuration and resolve the root for a notebook (see the module docstring).

    Logs warnings only (each stage saves its resolved settings beside its outputs) and says in one line
    when the profile is not the default: its numbers are a smoke check of the code path, not results.
    """
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    inline_figures()
    cfg = load_config(resolve_params(params_path), profile)
    paths = resolve_root(root)
    paths.root.mkdir(parents=True, exist_ok=True)
    print(f"profile {cfg.profile}; outputs under {paths.root.resolve()}")
    if cfg.profile != "default":
        print(
            f"note: the {cfg.profile} profile shrinks every budget to check the code path; its numbers are not "
            "results (the committed results are the default profile's, in reports/)"
        )
    return cfg, paths


def step_text(step: Any) -> str:
    """A settling step as a table shows it: ``never`` for None or NaN, else the number (``721``, ``953.5``)."""
    return NEVER if step is None or pd.isna(step) else f"{float(step):g}"


def settling_cell(stats: dict) -> str:
    """A group of runs in one table cell: "settled fraction / median settling step" (``0% / never``)."""
    return f"{stats['settled_fraction']:.0%} / {step_text(stats['settling_step_median'])}"


def readable(table: pd.DataFrame) -> pd.DataFrame:
    """``table`` as a notebook shows it, the same in every table: a missing value in a settling-step column
    (its name contains ``settling_step``) reads ``never``, that column's steps as plain numbers, and any
    other missing value reads an em dash. The metrics files keep their nulls; this changes only the display.
    """
    out = table.copy()
    for col in out.columns:
        if "settling_step" in str(col):
            out[col] = [step_text(v) for v in out[col]]
        elif out[col].isna().any():
            out[col] = out[col].astype(object).where(out[col].notna(), NOT_APPLICABLE)
    return out
