"""The headline metrics DVC shows: each value is read from the stage's detailed metrics, and they stay few."""

from __future__ import annotations

import json

import pytest

from gptd3.claims import STAGE_METRICS
from gptd3.config import load_config
from gptd3.headline import claims_headline, headline, lookup, spec

MAX_VALUES = 45
"""What ``dvc metrics show`` may print in all."""


def _read(repo, *parts):
    return json.loads(repo.joinpath("reports", "metrics", *parts).read_text())


@pytest.fixture(scope="module")
def committed(repo):
    claims = _read(repo, "claims.json")
    return load_config(repo / "params.yaml", claims["profile"]), claims


def test_every_headline_value_is_a_detailed_value(repo, committed):
    cfg, _ = committed
    for stage in STAGE_METRICS:
        detailed, shown = _read(repo, f"{stage}.json"), _read(repo, "headline", f"{stage}.json")
        assert shown == headline(stage, detailed, cfg)
        for name, value in shown.items():
            path = spec(stage, cfg)[name]
            if isinstance(path, tuple):
                assert value == pytest.approx(lookup(detailed, path[0]) / lookup(detailed, path[1]), rel=1e-12)
            else:
                assert value == lookup(detailed, path)


def test_claim_verdicts_are_the_judged_ones(repo, committed):
    _, claims = committed
    shown = _read(repo, "headline", "claims.json")
    assert shown == claims_headline(claims["claims"])
    assert set(shown.values()) <= {0, 1}
    assert {k.removeprefix("held_") for k in shown} == {c["id"] for c in claims["claims"] if c["held"] is not None}


def test_the_headline_stays_small(repo):
    files = sorted(repo.joinpath("reports", "metrics", "headline").glob("*.json"))
    assert len(files) == len(STAGE_METRICS) + 2  # and the state-aware GP's stage 07 and the claims
    assert sum(len(json.loads(f.read_text())) for f in files) <= MAX_VALUES


def test_a_missing_path_is_left_out_and_a_bad_one_named():
    assert headline("adapt", {}, load_config("params.yaml", "smoke")) == {}
    with pytest.raises(KeyError, match="stage1.x: no 'x'"):
        lookup({"stage1": {}}, "stage1.x")


def test_dvc_plots_draw_every_seed_of_the_default_profile(repo):
    """The learning-curve plots of dvc.yaml name one column per trained seed of the default profile (the
    columns `write_curves_csv` writes), so `dvc plots show` draws every seed, no more and no fewer."""
    import yaml

    cfg = load_config(repo / "params.yaml", "default")
    plots = [p for p in yaml.safe_load((repo / "dvc.yaml").read_text())["plots"] if isinstance(p, dict)]  # not images
    ys = {name: spec["y"] for p in plots for name, spec in p.items()}
    (stage1,) = [y["reports/plots/stage1_curves.csv"] for y in ys.values() if "reports/plots/stage1_curves.csv" in y]
    (stage2,) = [y["reports/plots/stage2_curves.csv"] for y in ys.values() if "reports/plots/stage2_curves.csv" in y]
    assert stage1 == [f"td3_1_s{s}" for s in cfg.stage1.seeds]
    s2 = cfg.stage2
    assert stage2 == [
        *(f"td3_2_s{s}" for s in s2.seeds),
        *(f"ddpg_s{s}" for s in s2.baseline_seeds),
        *(f"td3_s{s}" for s in s2.baseline_seeds),
    ]
