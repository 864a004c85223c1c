"""Shared pieces of the stage entry points: the result a notebook displays and small table I/O.

Every table a stage reads is checked against its schema (:func:`table_schema`) before the stage uses it
or writes anything: the columns, a finite number (or an integer) in every numeric cell, robot names of
the configuration, at least one row and rows for every robot the stage needs. A bad file ends in one
:class:`~gptd3.core.paths.InputError` line naming the file, the column and row, what was expected and the
command that rebuilds it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pandera.pandas as pa
from matplotlib.figure import Figure

from gptd3.core.config import Config
from gptd3.core.io import atomic_path, write_json
from gptd3.core.notebook import readable, settling_cell
from gptd3.core.numerics import machine
from gptd3.core.paths import Paths, cause
from gptd3.robot import data
from gptd3.viz.figures.common import save_figure

SAMPLE_COLUMNS = {c: {"robot": "robot", "sample": "integer"}.get(c, "number") for c in data.SAMPLE_COLUMNS}
"""Stage 01's ``data/samples.csv`` (:data:`gptd3.robot.data.SAMPLE_COLUMNS`): column -> kind of value."""
TEST_COLUMNS = {c: "robot" if c == "robot" else "number" for c in data.TEST_COLUMNS}
"""Stage 01's ``data/test.csv`` (:data:`gptd3.robot.data.TEST_COLUMNS`): column -> kind of value."""


@dataclass
class StageResult:
    """What a stage hands back to its notebook.

    Attributes:
        metrics: What the stage wrote to its metrics file.
        tables: Tables to display, as shown (:func:`gptd3.core.notebook.readable`: ``never`` where a run never settles).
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

    def __post_init__(self) -> None:
        self.tables = {name: readable(table) for name, table in self.tables.items()}


def write_metrics(paths: Paths, name: str, metrics: dict) -> None:
    """Write a stage's detailed metrics (``reports/metrics/<name>.json``, read by the report; the report
    stage copies the few headline values DVC shows from them, :mod:`gptd3.report.headline`). The file also says
    which machine and numerical code paths ran the stage (``machine``, :func:`gptd3.core.numerics.machine`;
    ``compare_metrics`` leaves it out, as it does wall times)."""
    write_json(paths.metric(name), {**metrics, "machine": machine()})


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """Write a table atomically."""
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")


def _numbers(s: pd.Series) -> pd.Series:
    return pd.to_numeric(s, errors="coerce").astype(float)


def _column(kind: str, robots: Sequence[str]) -> pa.Column:
    """A column of ``kind``: ``number`` (finite float), ``integer`` or ``robot`` (one of ``robots``).
    The checks see the cells as pandas parsed them, so a failure case is the file's own text."""
    if kind == "robot":
        names = ", ".join(repr(r) for r in robots)
        return pa.Column(None, pa.Check(lambda s: s.isin(robots), error="robot"), description=f"one of {names}")
    if kind == "integer":
        check = pa.Check(lambda s: np.isfinite(n := _numbers(s)) & (n == np.round(n)), error="integer")
        return pa.Column(None, check, description="an integer")
    return pa.Column(None, pa.Check(lambda s: np.isfinite(_numbers(s)), error="number"), description="a finite number")


def _has_rows(robot: str) -> pa.Check:
    return pa.Check(lambda df: bool((df["robot"] == robot).any()), error=f"no rows for robot {robot!r}")


def table_schema(columns: dict[str, str], robots: Sequence[str], required: Sequence[str] = ()) -> pa.DataFrameSchema:
    """The schema of a stage-01 table: ``columns`` (name -> ``number``, ``integer`` or ``robot``), robot
    names among ``robots``, at least one row, and rows for every robot of ``required``."""
    return pa.DataFrameSchema(
        {c: _column(kind, robots) for c, kind in columns.items()},
        checks=[pa.Check(lambda df: len(df) > 0, error="no rows"), *(_has_rows(r) for r in required)],
    )


def _shown(value: Any) -> str:
    """A cell as the message shows it: text quoted, numbers plain, NaN said to be an empty cell."""
    if isinstance(value, (float, np.floating)):
        return "NaN (an empty cell)" if np.isnan(value) else repr(float(value))
    return repr(int(value)) if isinstance(value, np.integer) else repr(value)


def _fault(cases: pd.DataFrame, schema: pa.DataFrameSchema) -> str:
    """The first fault of pandera's failure cases, in words: a missing column, no rows, the first bad cell
    (by row, then column), a robot without rows."""
    table = cases[cases["schema_context"] == "DataFrameSchema"]
    missing = table.loc[table["check"] == "column_in_dataframe", "failure_case"].tolist()
    if missing:
        return f"missing column {missing[0]!r} (expected columns {', '.join(schema.columns)})"
    if (table["check"] == "no rows").any():
        return f"no rows (expected a header and rows of the columns {', '.join(schema.columns)})"
    cells = cases[(cases["schema_context"] == "Column") & cases["index"].notna()]
    if len(cells):
        order = {c: i for i, c in enumerate(schema.columns)}
        first = cells.assign(_c=cells["column"].map(order)).sort_values(["index", "_c"], kind="stable").iloc[0]
        row, col = int(first["index"]), first["column"]
        expected = schema.columns[col].description
        return f"column {col!r} row {row} (line {row + 2}): expected {expected}, got {_shown(first['failure_case'])}"
    others = table[table["check"] != "no rows"]
    if len(others):
        return str(others["check"].iloc[0])
    first = cases.iloc[0]
    return f"column {first['column']!r}: {first['check']} failed ({first['failure_case']})"


def read_csv(paths: Paths, path: Path, stage: str, schema: pa.DataFrameSchema) -> pd.DataFrame:
    """Read a table a previous stage wrote, checked against ``schema``: a missing file names the command
    that makes it; an unreadable or bad one ends in one :class:`~gptd3.core.paths.InputError` line naming the
    file, the fault (column and row: row 0 is the first after the header) and that command."""
    try:
        df = pd.read_csv(paths.require(path, stage))
    except pd.errors.EmptyDataError:
        raise paths.bad(path, stage, "empty file (expected a header and rows)") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as exc:
        raise paths.bad(path, stage, f"not a readable CSV table ({cause(exc)})") from None
    try:
        return schema.validate(df, lazy=True)
    except pa.errors.SchemaErrors as exc:
        raise paths.bad(path, stage, _fault(exc.failure_cases, schema)) from None


def read_samples(cfg: Config, paths: Paths, robots: Sequence[str] | None = None) -> pd.DataFrame:
    """Stage 01's training samples, checked, with rows for every robot of ``robots`` (default: all)."""
    required = cfg.robot_names if robots is None else robots
    return read_csv(paths, paths.samples, "synthesize", table_schema(SAMPLE_COLUMNS, cfg.robot_names, required))


def read_test_set(cfg: Config, paths: Paths) -> pd.DataFrame:
    """Stage 01's held-out set, checked, with rows for every robot."""
    schema = table_schema(TEST_COLUMNS, cfg.robot_names, cfg.robot_names)
    return read_csv(paths, paths.test_set, "synthesize", schema)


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
    """``{family: {start: {backend: stats}}}`` as one row per family and one column per (start, backend), each
    cell "settled fraction / median settling step" (``100% / 721``, ``0% / never``); the rest is in the metrics."""
    cells = {
        fam: {(st, be): settling_cell(d) for st, per_b in summary[fam].items() for be, d in per_b.items()}
        for fam in families
    }
    table = pd.DataFrame.from_dict(cells, orient="index")
    table.columns = pd.MultiIndex.from_tuples(table.columns, names=["start", "backend"])
    return table.rename_axis("family")
