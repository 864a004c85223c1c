"""Episode metrics, the dwell settling definition and bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.core.config import with_overrides
from gptd3.evaluation.metrics import (
    bootstrap_ci,
    iae,
    median_or_none,
    rmse_after,
    settled_fraction,
    settling_ci,
    settling_step,
)
from gptd3.evaluation.tracking_rollouts import Episode, episode_metrics


def test_settling_step_without_dwell():
    e = np.array([0.5, 0.2, 0.04, 0.06, 0.03, 0.02, 0.01])
    assert settling_step(e, 0.05) == 4  # stays below from k = 4 to the end
    assert settling_step(np.array([0.01, 0.02]), 0.05) == 0
    assert settling_step(np.array([0.01, 0.06]), 0.05) is None  # above at the last step: never settled
    assert settling_step(np.array([0.3, 0.05, 0.01]), 0.05) == 2  # "below" is strict


def test_settling_needs_the_dwell():
    """A first entry shortly before the end is not settling: the final stretch must last dwell steps."""
    e = np.full(3001, 0.2)
    e[2987:] = 0.01  # inside for the last 13 steps of 3000
    assert settling_step(e, 0.05) == 2987
    assert settling_step(e, 0.05, dwell_steps=500) is None
    e[2500:] = 0.01  # inside from k = 2500: exactly 500 steps to K = 3000
    assert settling_step(e, 0.05, dwell_steps=500) == 2500
    e[2500] = 0.2  # one step later is too late
    assert settling_step(e, 0.05, dwell_steps=500) is None
    assert settling_step(np.full(3001, 0.01), 0.05, dwell_steps=500) == 0


def test_episode_metrics_settle_with_the_configured_tolerance_and_dwell(cfg):
    """With a 0.1 m tolerance and a 2.5 s dwell at 0.01 s steps over 1000 steps: an error of 0.09 m from
    k = 750 settles there (250 steps, exactly the dwell), from k = 751 it never does, and 0.11 m never."""
    sc = with_overrides(
        cfg,
        {
            "scenario.dt_s": 0.01,
            "scenario.episode_steps": 1000,
            "scenario.settle_tol_m": 0.1,
            "scenario.settle_dwell_s": 2.5,
        },
    ).scenario

    def settles(first: int, inside: float) -> int | None:
        e = np.full(1001, 0.5)
        e[first:] = inside
        return episode_metrics(Episode({"e_d": e}, 0.0), sc)["settling_step"]

    assert settles(750, 0.09) == 750
    assert settles(751, 0.09) is None
    assert settles(0, 0.11) is None


def test_errors():
    e = np.array([1.0, 0.5, 0.25, 0.0])
    assert iae(e, 0.01) == pytest.approx(0.0075)
    assert rmse_after(e, 2) == pytest.approx(np.sqrt(0.25**2 / 2))
    assert rmse_after(e, None) is None
    assert median_or_none([None, 3, 1]) == 2.0 and median_or_none([None]) is None
    assert settled_fraction([None, 3, 1, None]) == 0.5


def test_bootstrap_ci():
    x = np.arange(20.0)
    lo, hi = bootstrap_ci(x, np.mean, n=4000, seed=1)
    assert lo < np.mean(x) < hi
    assert hi - lo == pytest.approx(2 * 1.96 * np.std(x) / np.sqrt(20), rel=0.25)
    assert bootstrap_ci(x, seed=1) == bootstrap_ci(x, seed=1)  # seeded
    assert bootstrap_ci([3.0]) == [3.0, 3.0]


def test_settling_ci_counts_never_as_later_than_any():
    assert settling_ci([None] * 6, 3000) == [None, None]
    lo, hi = settling_ci([400, 410, 420, None, None, None], 3000)
    assert 400 <= lo <= 420 and hi is None  # half never settle: the upper end is "never"


def test_outrun_bound_of_a_line_faster_than_the_robot(cfg):
    """A straight target at v > v_max opens (v - v_max) T over the whole episode: the bound, and the
    outrun time is the whole episode; a robot at least as fast as the target has bound 0."""
    from gptd3.core.config import PathConfig
    from gptd3.evaluation.reachability import outrun
    from gptd3.robot.scenario import path_trajectory

    line = PathConfig(kind="line", center_m=(0.0, 0.0), radius_m=0.0, period_s=30.0, heading_rad=0.3, speed_m_s=0.2)
    target = path_trajectory(cfg.scenario, line)
    duration = target.t[-1] - target.t[0]
    fast = outrun(target, 0.15)
    assert fast["lag_bound_m"] == pytest.approx(0.05 * duration, rel=1e-6)
    assert fast["outrun_s"] == pytest.approx(duration + cfg.scenario.dt_s, abs=1e-9)  # every sample of the path
    assert outrun(target, 0.2 + 1e-9) == {"lag_bound_m": 0.0, "outrun_s": 0.0}


def test_top_speed_is_the_action_range_for_an_ideal_robot(cfg):
    """An ideal differential drive (v = r (w_l + w_r) / 2) is fastest driving straight at the action range,
    whatever the mixing clips; a robot that loses half its speed has half the top speed."""
    from gptd3.evaluation.reachability import top_speed

    r = cfg.robot.wheel_radius_m

    def ideal(u):
        return np.stack([r * u.sum(axis=1) / 2, np.zeros(len(u))], axis=1)

    expected = r * min(cfg.stage1.action_range, cfg.robot.wheel_limit_rad_s)
    assert top_speed(cfg, ideal) == pytest.approx(expected, rel=1e-12)
    assert top_speed(cfg, lambda u: ideal(u) / 2) == pytest.approx(expected / 2, rel=1e-12)
