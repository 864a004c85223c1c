"""The headline: at most eight named numbers that answer the paper's question at a glance, for DVC's tables.

``dvc metrics show`` prints one row per declared metrics file and one column per metric name across all of
them, so the pipeline declares a single small file, ``reports/metrics/headline.json``, written by the report
stage. Each value is copied from a detailed metrics file (``reports/metrics/<name>.json``, never typed in);
those detailed files (thousands of values) stay plain outputs, which ``dvc metrics show FILE`` and
``dvc metrics diff --targets FILE`` still read.

A path is ``(file, dotted key)``; a list index in the key is a number.
"""

from __future__ import annotations

from typing import Any

MAX_VALUES = 8
"""At most this many values, so that ``dvc metrics show`` fits a terminal."""

HEADLINE: dict[str, tuple[str, str]] = {
    "gp_mse_noise": ("claims", "summary.gp_worst_mse_over_noise"),
    "val_td3_1": ("evaluate", "validation.families.td3_1.settled_fraction"),
    "val_resid": ("evaluate", "validation.families.td3_residual.settled_fraction"),
    "plant_td3_1": ("stage1", "td3_1.origin.plant.settled_fraction"),
    "plant_mppi": ("stage1", "mppi.origin.plant.settled_fraction"),
    "ec_cut_pct": ("stage2", "improvement.plant.e_c_reduction_pct_median"),
    "held": ("claims", "summary.held"),
    "undecided": ("claims", "summary.undecided"),
}
"""Headline name -> where its value lives:

* ``gp_mse_noise``: the GP's one-step MSE over the sensor-noise variance, on the worst robot and output;
* ``val_td3_1``, ``val_resid``: the share of the blind validation scenarios that the chosen TD3_1 and the
  residual TD3_1 settle in (all seeds);
* ``plant_td3_1``, ``plant_mppi``: the share of runs from (0, 0) that TD3_1 and GP-MPPI settle in on the
  true plant;
* ``ec_cut_pct``: the median reduction of the formation error e_c that TD3_2 adds on the true plant (%);
* ``held``, ``undecided``: how many claims are held (decided) and how many are undecided (the rest of the
  judged claims are not held; ``summary.not_held`` in claims.json)."""
assert len(HEADLINE) <= MAX_VALUES


def lookup(metrics: Any, path: str) -> Any:
    """The value at a dotted ``path`` (list indices as numbers); KeyError where it does not exist."""
    node = metrics
    for key in path.split("."):
        if isinstance(node, list) and key.isdigit() and int(key) < len(node):
            node = node[int(key)]
        elif isinstance(node, dict) and key in node:
            node = node[key]
        else:
            raise KeyError(f"{path}: no {key!r}")
    return node


def _number(x: Any) -> float | int | None:
    return x if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def headline(metrics: dict[str, dict]) -> dict[str, float | int | None]:
    """The headline values from the detailed metrics by file name (``{"stage1": {...}, "claims": {...}}``).
    A name whose path is absent (a profile that skips a family) is left out; a missing number (a family that
    never settled) stays None."""
    out: dict[str, float | int | None] = {}
    for name, (file, path) in HEADLINE.items():
        try:
            out[name] = _number(lookup(metrics[file], path))
        except KeyError:
            continue
    return out
