"""The headline DVC shows: at most eight values, each copied from a detailed metrics file of the same run."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from gptd3.core.config import load_config
from gptd3.report.headline import HEADLINE, MAX_VALUES, headline, lookup


def _read(repo, name):
    return json.loads(repo.joinpath("reports", "metrics", f"{name}.json").read_text())


def test_the_headline_is_small_and_every_value_is_a_detailed_value(repo):
    shown = _read(repo, "headline")
    assert 0 < len(shown) <= MAX_VALUES and set(shown) <= set(HEADLINE)
    for name, value in shown.items():
        file, path = HEADLINE[name]
        assert value == lookup(_read(repo, file), path), name
    detailed = {file: _read(repo, file) for file, _ in HEADLINE.values()}
    assert shown == headline(detailed)


def test_dvc_declares_only_the_headline_as_metrics(repo):
    """One metrics file, so `dvc metrics show` prints one row; the detailed files stay plain outputs."""
    stages = yaml.safe_load((repo / "dvc.yaml").read_text())["stages"]
    declared = [next(iter(m)) if isinstance(m, dict) else m for s in stages.values() for m in s.get("metrics", [])]
    assert declared == ["reports/metrics/headline.json"]


def test_the_claims_summary_counts_every_judged_claim(repo):
    claims = _read(repo, "claims")
    s, rows = claims["summary"], claims["claims"]
    assert s["held"] + s["not_held"] + s["undecided"] + s["not_judged"] == len(rows)
    assert s["undecided"] == sum(not c["decided"] for c in rows if c["held"] is not None)
    gp = next(c["values"] for c in rows if c["id"] == "gp_mse")
    assert s["gp_worst_mse_over_noise"] == max(gp["worst_ratio_v"], gp["worst_ratio_omega"])


def test_a_missing_path_is_left_out_and_a_bad_one_named():
    assert headline({"stage1": {}, "claims": {}, "evaluate": {}, "stage2": {}}) == {}
    with pytest.raises(KeyError, match="stage1.x: no 'x'"):
        lookup({"stage1": {}}, "stage1.x")


def test_dvc_plots_draw_every_seed_of_the_default_profile(repo):
    """The learning-curve plots of dvc.yaml name one column per trained seed of the default profile (the
    columns `write_curves_csv` writes), so `dvc plots show` draws every seed, no more and no fewer."""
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


def test_dvc_metrics_show_fits_a_terminal(repo):
    """`dvc metrics show` prints one row for the headline file, no line over 160 characters."""
    import os
    import shutil
    import subprocess
    import sys

    beside = Path(sys.executable).parent / "dvc"  # the environment's own DVC
    dvc = str(beside) if beside.is_file() else shutil.which("dvc")
    env = {**os.environ, "DVC_NO_ANALYTICS": "1", "COLUMNS": "400"}
    out = subprocess.run([dvc, "metrics", "show"], cwd=repo, env=env, capture_output=True, text=True, check=True)
    lines = [ln for ln in out.stdout.splitlines() if ln.strip()]
    print(out.stdout, file=sys.stderr)
    assert len(lines) == 2 and lines[1].startswith("reports/metrics/headline.json")
    assert max(map(len, lines)) <= 160
