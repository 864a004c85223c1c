"""Episode metrics and bootstrap intervals."""

from __future__ import annotations

import numpy as np
import pytest

from gptd3.evaluation import bootstrap_ci, iae, median_or_none, rmse_after, settling_step


def test_settling_step():
    e = np.array([0.5, 0.2, 0.04, 0.06, 0.03, 0.02, 0.01])
    assert settling_step(e, 0.05) == 4  # stays below from k = 4 to the end
    assert settling_step(np.array([0.01, 0.02]), 0.05) == 0
    assert settling_step(np.array([0.01, 0.06]), 0.05) is None  # above at the last step: never settled
    assert settling_step(np.array([0.3, 0.05, 0.01]), 0.05) == 2  # "below" is strict


def test_errors():
    e = np.array([1.0, 0.5, 0.25, 0.0])
    assert iae(e, 0.01) == pytest.approx(0.0075)
    assert rmse_after(e, 2) == pytest.approx(np.sqrt(0.25**2 / 2))
    assert rmse_after(e, None) is None
    assert median_or_none([None, 3, 1]) == 2.0 and median_or_none([None]) is None


def test_bootstrap_ci():
    x = np.arange(20.0)
    lo, hi = bootstrap_ci(x, np.mean, n=4000, seed=1)
    assert lo < np.mean(x) < hi
    assert hi - lo == pytest.approx(2 * 1.96 * np.std(x) / np.sqrt(20), rel=0.25)
    assert bootstrap_ci(x, seed=1) == bootstrap_ci(x, seed=1)  # seeded
    assert bootstrap_ci([3.0]) == [3.0, 3.0]
