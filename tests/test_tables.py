"""The tables notebooks display: a run that never settles reads the same everywhere, the stage-1 summary is
one row per family, and the metrics the tables come from keep their nulls."""

from __future__ import annotations

import numpy as np
import pandas as pd

from gptd3.core.notebook import NEVER, NOT_APPLICABLE, readable, step_text
from gptd3.stages.common import StageResult, summary_table


def _stats(fraction: float, median: float | None) -> dict:
    return {"settled_fraction": fraction, "settling_step_median": median, "iae_median": 1.0, "runs": ["a"]}


def test_a_run_that_never_settles_reads_never_whether_none_or_nan():
    df = pd.DataFrame(
        {
            "settling_step": [721, None],  # pandas makes this a float column: 721.0, NaN
            "settling_step_median": pd.Series([None, None], dtype=object),  # every run unsettled: None
            "rmse": [0.02, np.nan],
            "iae": [3.6, 12.3],
        }
    )
    shown = readable(df)
    assert shown["settling_step"].tolist() == ["721", NEVER]
    assert shown["settling_step_median"].tolist() == [NEVER, NEVER]
    assert shown["rmse"].tolist() == [0.02, NOT_APPLICABLE]
    assert shown["iae"].tolist() == [3.6, 12.3]  # columns without a missing value stay numbers
    assert df["settling_step"].isna().tolist() == [False, True]  # the input is left as it was
    assert [step_text(v) for v in (None, np.nan, 953.5, 1051.0)] == [NEVER, NEVER, "953.5", "1051"]


def test_stage1_summary_is_one_row_per_family():
    starts, backends = ("origin", "untrained"), ("gp", "plant", "kinematic")
    summary = {
        "pid": {s: {b: _stats(0.0, None) for b in backends} for s in starts},
        "kanayama": {s: {b: _stats(1.0, 721.0) for b in backends} for s in starts},
        "td3_1": {s: {b: _stats(0.5, 953.5) for b in backends} for s in starts},
    }
    table = summary_table(summary, ["pid", "kanayama", "td3_1"])
    assert table.shape == (3, 6) and list(table.index) == ["pid", "kanayama", "td3_1"]
    assert list(table.columns.names) == ["start", "backend"]
    assert table.loc["pid", ("origin", "gp")] == f"0% / {NEVER}"
    assert table.loc["kanayama", ("untrained", "kinematic")] == "100% / 721"
    assert table.loc["td3_1", ("origin", "plant")] == "50% / 953.5"


def test_stage_results_show_every_table_the_same_way():
    selection = pd.DataFrame([{"variant": "mean", "settling_step_median": None, "s0": 0.0, "s1": np.nan}])
    result = StageResult({"settling_step_median": None}, {"selection": selection})
    row = result.tables["selection"].iloc[0]
    assert (row["settling_step_median"], row["s1"]) == (NEVER, NOT_APPLICABLE)
    assert result.metrics["settling_step_median"] is None  # what is written to JSON keeps its null
