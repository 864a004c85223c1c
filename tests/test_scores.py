"""rliable's scores over scenarios x seeds: the speed score, IQM, its stratified interval and the probability of
improvement, on tables small enough to compute by hand."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.evaluation import scores


def test_the_speed_score_is_the_bound_over_the_settling_step():
    assert scores.speed_score(None, 100) == 0.0  # never settles
    assert scores.speed_score(200, 100) == 0.5
    assert scores.speed_score(80, 100) == 1.0  # at or below the bound
    assert scores.speed_score(0, 0) == 1.0 and scores.speed_score(5, 0) == 0.0
    t = scores.tables([[200, None], [100, 400]], [100, 200])
    assert t["settled"].tolist() == [[1.0, 0.0], [1.0, 1.0]]
    assert t["speed"].tolist() == [[0.5, 0.0], [1.0, 0.5]]


def test_iqm_and_improvement_match_the_hand_computed_values():
    table = np.arange(8.0).reshape(2, 4)
    assert scores.iqm(table) == pytest.approx(3.5)  # the middle four of 0..7: 2, 3, 4, 5
    x = np.array([[1.0, 2.0], [3.0, 4.0]])
    # scenario 0: both runs beat 0 (1); scenario 1: 2 < 4, 4 = 4 counts a half (0.25); mean 0.625
    assert scores.probability_of_improvement(x, np.array([[0.0, 4.0]])) == pytest.approx(0.625)
    assert scores.probability_of_improvement(x, x) == 0.5


def test_the_interval_is_seeded_and_leaves_numpys_generator_alone():
    rng = np.random.default_rng(0)
    table = rng.uniform(size=(5, 12))
    np.random.seed(123)  # noqa: NPY002 (rliable draws from the legacy global generator)
    before = np.random.get_state()[1].copy()  # noqa: NPY002
    lo, hi = scores.iqm_ci(table, seed=3, reps=300)
    assert [lo, hi] == scores.iqm_ci(table, seed=3, reps=300)
    assert lo < scores.iqm(table) < hi
    assert (np.random.get_state()[1] == before).all()  # noqa: NPY002
    assert scores.iqm_ci(np.ones((3, 4)), reps=50) == [1.0, 1.0]


def test_bad_tables_give_one_line_errors():
    with pytest.raises(ValueError, match=r"one settling step per scenario \(2\)"):
        scores.tables([[1, 2, 3]], [10, 10])
    with pytest.raises(ValueError, match="non-empty"):
        scores.iqm(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="the same scenarios, got 2 and 3"):
        scores.probability_of_improvement(np.ones((2, 2)), np.ones((1, 3)))


def test_the_stratified_interval_does_not_see_a_seed_that_fails_everywhere():
    """Why the settled share keeps its two-way interval (docs/method.md): rliable redraws the runs of each
    scenario apart, so two good seeds and one bad give a narrow interval, where a redraw of whole seeds spans
    most of [0, 1]."""
    from gptd3.evaluation.metrics import settled_ci_two_way

    seeds_differ = np.vstack([np.ones(48), np.zeros(48), np.ones(48)])
    lo, hi = scores.mean_ci(seeds_differ, reps=500)
    lo2, hi2 = settled_ci_two_way(seeds_differ, 2000)
    assert hi - lo < 0.3 < hi2 - lo2


def test_each_learned_family_is_compared_with_kanayama_and_gp_mppi():
    from gptd3.evaluation.generalisation import improvements
    from gptd3.evaluation.scores import summarise

    bounds = [100, 100]
    families = {
        "pid": summarise({"pid": [None, None]}, bounds, 3000),
        "kanayama": summarise({"kanayama": [200, None]}, bounds, 3000),  # speed 0.5, 0
        "mppi": summarise({"mppi": [100, 100]}, bounds, 3000),  # speed 1, 1
        "td3_1": summarise({"td3_1_s0": [100, 400], "td3_1_s1": [None, 200]}, bounds, 3000),  # 1, .25 / 0, .5
    }
    out = improvements(families)
    assert set(out) == {"td3_1"} and set(out["td3_1"]) == {"kanayama", "mppi"}
    # speed over Kanayama: scenario 0 (1 > .5, 0 < .5) 1/2; scenario 1 (.25 > 0, .5 > 0) 1; mean 3/4
    assert out["td3_1"]["kanayama"]["speed"] == pytest.approx(0.75)
    # speed over GP-MPPI: no run beats 1 anywhere, one ties at scenario 0 (a half of a half): 1/8
    assert out["td3_1"]["mppi"]["speed"] == pytest.approx(0.125)
    # settled over Kanayama: scenario 0 (1 = 1, 0 < 1) 1/4; scenario 1 (both settle, Kanayama not) 1; mean 5/8
    assert out["td3_1"]["kanayama"]["settled"] == pytest.approx(0.625)
