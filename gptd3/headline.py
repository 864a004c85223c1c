"""Headline metrics: a few named numbers per stage, read from its detailed metrics, for DVC's tables.

``dvc metrics show`` and ``dvc exp show`` print every value of every declared metrics file, so the stages'
detailed JSON files (thousands of values: per robot, per start, per budget) are outputs for the report,
and each stage also writes ``reports/metrics/headline/<stage>.json``: the values below, each copied from
the detailed file (or the ratio of two of its values), never typed in. Those small files are the
pipeline's DVC metrics, so ``dvc metrics diff`` between two commits lists what changed.

Paths are dotted keys into the detailed metrics (a list index is a number).
"""

from __future__ import annotations

from typing import Any

from gptd3.config import Config

_FAMILIES = ("td3_1", "td3_residual", "kanayama", "mppi")
"""The stage-1 families whose true-plant settling is a headline (the default TD3_1, the residual, the
strongest classical law and the planner)."""


def spec(stage: str, cfg: Config) -> dict[str, str | tuple[str, str]]:
    """Headline name -> the path of its value in ``stage``'s detailed metrics (or a ratio of two)."""
    robot, motors, starts = cfg.stage1.eval_robot, cfg.plant.motors, tuple(cfg.scenario.starts)
    wall = {"wall_s": "wall_seconds"}
    return {
        "data": {
            f"hold_bias_v_over_noise_{robot}": f"motor_response.{motors}.{robot}.hold_bias_v",
            f"rise_s_{robot}": f"motor_response.{motors}.{robot}.rise_s",
            **wall,
        },
        "gp": {
            "gp_mse_v_over_noise": ("mse_v", "noise_var_v"),
            "gp_mse_omega_over_noise": ("mse_omega", "noise_var_omega"),
            **wall,
        },
        "stage1": {
            **{f"{f}_{s}_plant_settled": f"{f}.{s}.plant.settled_fraction" for f in _FAMILIES for s in starts},
            **{f"td3_1_{s}_plant_median_step": f"td3_1.{s}.plant.settling_step_median" for s in starts},
            **wall,
        },
        "stage2": {
            "gptd3_e_c_reduction_pct_plant": "improvement.plant.e_c_reduction_pct_median",
            "gptd3_e_c_reduction_pct_plant_ci_low": "improvement.plant.e_c_reduction_pct_ci95.0",
            "gptd3_e_c_reduction_pct_plant_ci_high": "improvement.plant.e_c_reduction_pct_ci95.1",
            **wall,
        },
        "evaluate": {
            "top_speed_m_s_gp": "reachability.top_speed_m_s.gp",
            "top_speed_m_s_true": "reachability.top_speed_m_s.true_steady_state",
            "td3_1_validation_settled": "validation.families.td3_1.settled_fraction",
            "td3_1_validation_settled_ci_low": "validation.families.td3_1.ci95.0",
            "td3_1_validation_settled_ci_high": "validation.families.td3_1.ci95.1",
            "td3_residual_validation_settled": "validation.families.td3_residual.settled_fraction",
            **wall,
        },
        "adapt": wall,
        "state_gp": {
            "mppi_torque_limited_twist_gp_origin_settled": (
                "control.torque_limited.command_and_twist.mppi.starts.origin.settled_fraction"
            ),
            **wall,
        },
    }.get(stage, {})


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


def _number(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and not isinstance(x, bool) else None


def headline(stage: str, metrics: dict, cfg: Config) -> dict[str, float | None]:
    """The headline values of ``stage`` from its detailed ``metrics`` (names whose path is absent, as in a
    profile that skips a family, are left out; a missing number such as "never settled" stays None)."""
    out: dict[str, float | None] = {}
    for name, path in spec(stage, cfg).items():
        try:
            if isinstance(path, tuple):
                num, den = (_number(lookup(metrics, p)) for p in path)
                value = None if num is None or not den else num / den
            else:
                value = _number(lookup(metrics, path))
        except KeyError:
            continue
        out[name] = value
    return out


def claims_headline(claims: list[dict]) -> dict[str, int]:
    """Every judged claim's verdict as 1 (held) or 0 (not held); claims with nothing to judge are left out."""
    return {f"held_{c['id']}": int(c["held"]) for c in claims if isinstance(c["held"], bool)}
