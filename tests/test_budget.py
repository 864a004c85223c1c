"""The report's section on TD3_1's training budget and the candidates (issue 42), from real (smoke) sweeps: the
numbers it prints are the summaries', its verdicts follow the intervals, and its figure is drawn."""

from __future__ import annotations

import copy
import json

import pytest
import yaml

from gptd3.core.paths import Paths
from gptd3.evaluation.sweeps import plant_conditions
from gptd3.evaluation.tracking_rollouts import STARTS
from gptd3.models.gp import save_models
from gptd3.report.budget import BUDGET, CAUSES, budget_view, causes_view, draw, load_sweeps
from gptd3.report.environment import pct, render
from gptd3.sweep import main as sweep_main


@pytest.fixture(scope="module")
def sweeps(all_gps, tmp_path_factory):
    """The TD3_1 budget sweep (150 and 300 steps, 2 seeds) and the candidates' sweep (paper and noise 0.3, 1 seed)
    in the smoke profile, their summaries where the report reads them."""
    root = tmp_path_factory.mktemp("budget")
    save_models(all_gps, Paths(root).gp_models)
    base = ["--profile", "smoke", "--root", str(root), "--runner", "local", "--workers", "1", "--no-dvc"]
    fixed = ["--set", "stage1.train_dynamics=mean"]
    steps = ["--set", "stage1.total_steps=150,300", "--plant", "--no-robustness"]
    assert sweep_main([*base, "--name", "budget", "--seeds", "0,1", *steps, *fixed]) == 0
    assert (
        sweep_main(
            [
                *base,
                "--name",
                "causes",
                "--seeds",
                "0",
                "--ablation",
                "paper,noise_0.3",
                *fixed,
                "--set",
                "stage1.total_steps=150",
            ]
        )
        == 0
    )
    return root


def test_the_section_prints_the_summaries_numbers(sweeps, tmp_path, smoke_cfg):
    s = load_sweeps(sweeps)
    assert s["budget"]["td3_residual"] is None and s["causes"] is not None
    budget, causes = budget_view(s), causes_view(s)
    t1 = budget["families"]["td3_1"]
    assert [r["steps"] for r in t1["rows"]] == [150, 300] and t1["first"]["seeds"] == 2
    raw = json.loads((sweeps / BUDGET["td3_1"]).read_text())
    by_steps = {x["overrides"]["stage1.total_steps"]: x["validation"] for x in raw["settings"]}
    assert t1["first"]["settled"] == by_steps[150]["settled_fraction_mean"]
    assert t1["last"]["ci"] == by_steps[300]["settled_fraction_ci95_two_way"]
    plant = raw["settings"][0]["plant"]
    assert list(plant) == plant_conditions(smoke_cfg, robustness=False)  # --no-robustness
    assert t1["first"]["grid_plant"] == plant["figure_eight grid, feasible starts"]["settled_fraction_mean"]
    assert t1["moved"] == (t1["best"] is not t1["first"] and t1["best"]["ci"][0] > t1["first"]["ci"][1])
    text = render("budget.md.j2", {"budget": budget, "causes": causes, "starts": STARTS})
    assert "| td3_1 | 150 | 2 |" in text and "| td3_1 | 300 | 2 |" in text
    assert (
        f"is {pct(t1['first']['settled'])} ({pct(t1['first']['ci'][0])} … {pct(t1['first']['ci'][1])}) at 150" in text
    )
    assert ("More training moves" if t1["moved"] else "More training does not move") in text
    assert "| noise_0.3 | exploration noise 0.3 |" in text and "| paper |" in text
    best = causes["best"]
    assert causes["raises"] == (best["settled"] > causes["paper"]["settled"])
    if causes["raises"]:
        assert f"**noise_0.3 moves the settled share most**: {pct(best['settled'])}" in text
    else:
        paper = pct(causes["paper"]["settled"])
        assert f"**No candidate raises the settled share** above the paper configuration's {paper}" in text
    assert draw(s, tmp_path / "budget.png").stat().st_size > 10_000


def test_the_verdicts_follow_the_intervals(sweeps):
    s = load_sweeps(sweeps)
    moved = copy.deepcopy(s)
    first, last = sorted(moved["budget"]["td3_1"]["settings"], key=lambda x: x["overrides"]["stage1.total_steps"])
    first["validation"].update(settled_fraction_mean=0.5, settled_fraction_ci95_two_way=[0.4, 0.6])
    last["validation"].update(settled_fraction_mean=0.97, settled_fraction_ci95_two_way=[0.9, 1.0])
    t1 = budget_view(moved)["families"]["td3_1"]
    assert t1["moved"] and t1["reached"] == 300 and not t1["overlap_first_last"]
    last["validation"].update(settled_fraction_mean=0.62, settled_fraction_ci95_two_way=[0.5, 0.7])
    t1 = budget_view(moved)["families"]["td3_1"]
    assert not t1["moved"] and t1["reached"] is None and t1["overlap_first_last"]
    text = render("budget.md.j2", {"budget": budget_view(moved), "causes": None, "starts": STARTS})
    assert "More training does not move" in text and "No budget reaches 95%" in text


def test_without_sweeps_the_section_says_so(tmp_path):
    s = load_sweeps(tmp_path)
    assert budget_view(s) is None and causes_view(s) is None
    text = render("budget.md.j2", {"budget": None, "causes": None, "starts": STARTS})
    assert "are not committed yet" in text and "is not committed yet" in text
    with pytest.raises(FileNotFoundError, match="make budget"):
        draw(s, tmp_path / "x.png")


def test_the_sweep_files_are_the_report_stages_deps(repo):
    """Where a sweep the report reads is committed, the report stage depends on it."""
    deps = yaml.safe_load((repo / "dvc.yaml").read_text())["stages"]["report"]["deps"]
    for rel in (*BUDGET.values(), CAUSES):
        assert ((repo / rel).is_file()) == (rel in deps), rel
