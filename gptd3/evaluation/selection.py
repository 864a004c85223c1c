"""The rule that chooses the default TD3_1 and the default residual TD3_1: each family's training-dynamics
variant that scores best on the blind validation set (:mod:`gptd3.evaluation.validation`), never on a
test condition.

The candidates of a family are its variants (``mean``, ``posterior``, ``randomised``), each trained on
``stage1.variant_seeds``. A variant's score is the settled share of its seeds' runs over the feasible
validation scenarios (dwell definition); ties go to the lower median settling step (a run that never
settles counts as never), then to the simpler variant (the order of
:data:`~gptd3.core.config.TRAIN_DYNAMICS`). The ranking and every variant's score with its 95 % interval are
recorded in ``stage1.json``.
"""

from __future__ import annotations

import pandas as pd

from gptd3.core.config import TRAIN_DYNAMICS, Config
from gptd3.evaluation.validation import ValidationSet

RULE = "highest settled share on the feasible validation scenarios, then the lower median settling step"


def ranking(table: dict[str, dict]) -> list[str]:
    """The variants best first: higher settled share, then lower median settling step (unsettled =
    never), then the table's order (the simpler variant)."""
    order = list(table)
    return sorted(
        order,
        key=lambda v: (
            -table[v]["settled_fraction"],
            table[v]["settling_step_median_unsettled_as_never"],
            order.index(v),
        ),
    )


def select_dynamics(cfg: Config, vset: ValidationSet, candidates: dict[str, dict[str, object]]) -> dict:
    """Score every variant's trained seeds on the validation set and pick the best.

    Args:
        vset: The validation set.
        candidates: ``{variant: {run name: controller}}`` for the variants of
            :data:`~gptd3.core.config.TRAIN_DYNAMICS`.

    Returns:
        ``{"chosen", "best_on_validation", "mode", "rule", "ranking", "seeds", "variants": {variant:
        score (ValidationSet.score)}}``; ``chosen`` is ``stage1.train_dynamics`` unless that is
        ``select``.
    """
    table = {}
    for variant in TRAIN_DYNAMICS:
        runs = candidates[variant]
        table[variant] = vset.score({name: vset.settling_steps(c) for name, c in runs.items()})
    ranked = ranking(table)
    mode = cfg.stage1.train_dynamics
    return {
        "chosen": ranked[0] if mode == "select" else mode,
        "best_on_validation": ranked[0],
        "mode": mode,
        "rule": RULE,
        "ranking": ranked,
        "seeds": list(cfg.stage1.variant_seeds),
        "variants": table,
    }


def selection_table(selection: dict) -> pd.DataFrame:
    """``{family: selection}`` (as :func:`select_dynamics` returns each) as one row per (family, variant): its
    rank, settled fraction with its 95 % interval, median settling step and each run's settled fraction."""
    return pd.DataFrame(
        [
            {
                "family": fam,
                "variant": v,
                "rank": sel["ranking"].index(v) + 1,
                "settled_fraction": d["settled_fraction"],
                "ci95": "{:.2f}-{:.2f}".format(*d["ci95"]),
                "settling_step_median": d["settling_step_median"],
                **{run.rsplit("_", 1)[-1]: f for run, f in d["per_run"].items()},
            }
            for fam, sel in selection.items()
            for v, d in sel["variants"].items()
        ]
    )
