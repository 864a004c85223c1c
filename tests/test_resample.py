"""Flip probabilities: bootstrap redraws of a run's seeds, and verdicts and findings worded by them."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.evaluation.metrics import bootstrap_ci
from gptd3.evaluation.resample import flip_probability, replicate_fn, resample_metrics, seed_set
from gptd3.evaluation.scores import summarise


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


def test_the_seed_sets_are_the_first_and_second_half_of_each_familys_seeds():
    names = [f"td3_1_s{i}" for i in range(20)] + ["td3_1_mean_s0", "td3_1_mean_s1", "td3_1_mean_s2", "kanayama"]
    a, b = seed_set("A")(names), seed_set("B")(names)
    assert [names[i] for i in a] == [f"td3_1_s{i}" for i in range(10)] + ["td3_1_mean_s0", "kanayama"]
    assert [names[i] for i in b] == [f"td3_1_s{i}" for i in range(10, 20)] + ["td3_1_mean_s1", "td3_1_mean_s2"] + [
        "kanayama"
    ]
    assert seed_set("A")(["0", "1"]) == [0] and seed_set("B")(["0", "1"]) == [1]  # the smoke profile: one seed each
    with pytest.raises(ValueError, match="seed set: expected one of A, B, got 'C'"):
        seed_set("C")


def test_a_seed_set_recomputes_every_summary_from_its_half():
    settling = _summary({"td3_1_s0": [100, None], "td3_1_s1": [300, 310], "kanayama": [7, 7]})
    per_seed = {"seeds": [0, 1, 2, 3], "delta": [1.0, 2.0, 3.0, 4.0], "delta_median": 2.5, "delta_ci95": [1, 4]}
    score = summarise({"td3_1_s0": [10, None], "td3_1_s1": [20, 40]}, [10, 10], 100)
    draw = replicate_fn({"s": settling, "p": per_seed, "v": score})
    a, b = draw(seed_set("A")), draw(seed_set("B"))
    assert a["s"]["runs"] == ["td3_1_s0", "td3_1_s0", "kanayama", "kanayama"] and a["s"]["settled_fraction"] == 0.75
    assert b["s"]["settling_steps"] == [300, 310, 7, 7] and b["s"]["settling_step_median"] == 153.5
    assert a["p"]["delta"] == [1.0, 2.0] and b["p"]["delta_median"] == 3.5
    assert b["p"]["delta_ci95"] == bootstrap_ci([3.0, 4.0])  # the interval the stage computes on those seeds
    assert a["v"]["settled_fraction"] == 0.5 and list(a["v"]["per_run"]) == ["td3_1_s0"]
    assert b["v"]["settled_fraction"] == 1.0 and b["v"]["speed_iqm"] == pytest.approx(0.375)  # 10/20, 10/40
    assert score["settled_fraction"] == 0.75  # the run itself is not changed
