"""Flip probabilities: bootstrap redraws of a run's seeds, and verdicts and findings worded by them."""

from __future__ import annotations

import numpy as np

from gptd3.evaluation.resample import flip_probability, replicate_fn, resample_metrics


def _summary(steps_by_seed: dict[str, list]) -> dict:
    runs = [name for name, steps in steps_by_seed.items() for _ in steps]
    steps = [s for v in steps_by_seed.values() for s in v]
    return {"settling_steps": steps, "runs": runs, "settled_fraction": 0.5, "settling_step_median": 1.0}


def test_a_redraw_keeps_each_seeds_runs_together_and_recomputes_the_summary():
    node = _summary({"td3_1_s0": [100, 120], "td3_1_s1": [None, None], "td3_1_s2": [300, 310]})
    rng = np.random.default_rng(0)
    for _ in range(20):
        rep = resample_metrics({"a": {"b": node}}, rng)["a"]["b"]
        pairs = list(zip(rep["runs"][::2], rep["settling_steps"][::2], rep["settling_steps"][1::2], strict=True))
        assert all(
            {"td3_1_s0": (100, 120), "td3_1_s1": (None, None), "td3_1_s2": (300, 310)}[r] == (a, b) for r, a, b in pairs
        )
        settled = [s for s in rep["settling_steps"] if s is not None]
        assert rep["settled_fraction"] == len(settled) / 6
        assert rep["settling_step_median"] == (float(np.median(settled)) if settled else None)
    assert node["settled_fraction"] == 0.5  # the original is not changed


def test_a_deterministic_controller_does_not_vary():
    node = _summary({"kanayama": [500, 510, None]})
    reps = [resample_metrics(node, np.random.default_rng(i)) for i in range(10)]
    assert all(r["settling_steps"] == node["settling_steps"] for r in reps)


def test_per_seed_lists_are_redrawn_together_with_their_medians_and_intervals():
    node = {
        "seeds": [0, 1, 2, 3],
        "delta": [1.0, 2.0, 3.0, 40.0],
        "delta_median": 2.5,
        "delta_ci95": [1, 40],
        "other": [9.0, 9.0, 9.0, 9.0],
        "label": "x",
    }
    draw = replicate_fn({"improvement": node})
    medians = set()
    for i in range(50):
        rep = draw(np.random.default_rng(i))["improvement"]
        by_seed = dict(zip(node["seeds"], node["delta"], strict=True))
        assert rep["delta"] == [by_seed[s] for s in rep["seeds"]]
        assert rep["delta_median"] == float(np.median(rep["delta"]))
        assert rep["delta_ci95"][0] <= rep["delta_ci95"][1]
        assert rep["label"] == "x"
        medians.add(rep["delta_median"])
    assert len(medians) > 3  # the redraws do move the median


def test_flip_probability_counts_the_replicates_that_read_differently():
    assert flip_probability(lambda r: r > 0, [1, 2, -1, 3], True) == 0.25
    assert flip_probability(lambda r: r > 0, [1, 2], None) is None
