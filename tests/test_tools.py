"""The developer tools: the metrics comparison of two runs."""

from __future__ import annotations

import json

from gptd3.tools.compare_metrics import compare, differences, main


def _run(root, **files):
    d = root / "reports" / "metrics"
    d.mkdir(parents=True)
    for name, value in files.items():
        (d / f"{name}.json").write_text(json.dumps(value))
    return root


def test_differences_skip_timings_and_name_each_key():
    a = {"x": [1, {"y": 2.0}], "wall_s": 3, "fit_seconds": 1, "steps_per_s": 9.0, "z": 1}
    b = {"x": [1, {"y": 2.5}], "wall_s": 4, "fit_seconds": 2, "steps_per_s": 3.0, "w": 1}
    assert list(differences(a, b)) == ["w (only in the second)", "x.1.y: 2.0 != 2.5", "z (only in the first)"]
    assert list(differences({"a": 1}, {"a": 1.0})) == ["a: 1 != 1.0"]  # a type change counts
    rates = {"steps_per_s": 21.5, "episodes_per_s_alone": 3.0, "per_seed": [1]}
    assert list(differences(rates, {"steps_per_s": 21.8, "episodes_per_s_alone": 2.0, "per_seed": [2]})) == [
        "per_seed.0: 1 != 2"
    ]
    # where a stage ran is a run fact, not a result; a "machines" key is still compared
    here, there = {"machine": {"cpu": "A", "avx512": True}}, {"machine": {"cpu": "B", "avx512": False}}
    assert list(differences(here, there)) == []
    assert list(differences({"machines": 1}, {"machines": 2})) == ["machines: 1 != 2"]


def test_compare_runs(tmp_path, capsys):
    a = _run(tmp_path / "a", stage1={"s": 1, "minutes": 2}, timings={"t": 1})
    b = _run(tmp_path / "b", stage1={"s": 1, "minutes": 3}, timings={"t": 2})
    assert compare(a, b) == [] and main([str(a), str(b)]) == 0
    c = _run(tmp_path / "c", stage1={"s": 2}, gp={})
    assert compare(a, c) == ["gp.json (only in " + str(c) + ")", "stage1.json:s: 1 != 2"]
    assert main([str(a), str(c)]) == 1
    assert "stage1.json:s" in capsys.readouterr().out


def test_check_repro_verdict(tmp_path):
    """``make check-repro``'s comparison of the two runs: identical metrics (timings aside) pass, and a
    differing metric is named with its file and key."""
    from gptd3.tools.check_repro import verdict

    a = _run(tmp_path / "a", gp={"mll": [1.0, 2.0], "fit_seconds": 3}, stage1={"r": 0.5}, timings={"t": 1})
    b = _run(tmp_path / "b", gp={"mll": [1.0, 2.0], "fit_seconds": 4}, stage1={"r": 0.5}, timings={"t": 2})
    assert verdict(a, b) == (["check-repro: pinned and narrow: every metric identical (2 metric files)"], 0)
    c = _run(tmp_path / "c", gp={"mll": [1.0, 2.0000000000000004]}, stage1={"r": 0.5})
    lines, code = verdict(a, c, ("x", "y"))
    assert code == 1
    assert lines == [
        "check-repro: x and y: 1 differing keys (2 metric files):",
        "  gp.json:mll.1: 2.0 != 2.0000000000000004",
    ]


def test_compare_verdicts_tells_a_contradiction_from_an_undecided_lean():
    """Two runs' claims: a verdict both call decided and disagree on is contradicted (exit 1); one decided in
    only one run is listed, not counted; findings reverse only where both readings are decided."""
    from gptd3.tools.compare_verdicts import claim_changes, finding_changes

    def claim(id_, held, decided, flip):
        return {"id": id_, "held": held, "decided": decided, "flip_probability": flip}

    a = [claim("same", True, True, 0.0), claim("flip", True, True, 0.0), claim("lean", True, False, 0.4)]
    b = [claim("same", True, True, 0.02), claim("flip", False, True, 0.05), claim("lean", False, True, 0.0)]
    lines, contradicted = claim_changes(a, b)
    assert contradicted == 1 and len(lines) == 2
    assert lines[0].startswith("claim flip: CONTRADICTED")
    assert lines[1].startswith("claim lean: decided in one run only")
    from gptd3.report.findings import Reading

    fa = {
        "x": Reading("A beats B by 3 %.", {"best": "A"}, 0.0),
        "y": Reading("A beats B by 3 %.", {"best": "A"}, 0.3),
        "z": Reading("A beats B.", {"best": "A"}, 0.0),
    }
    fb = {
        "x": Reading("B beats A by 4 %.", {"best": "B"}, 0.05),
        "y": Reading("B beats A by 1 %.", {"best": "B"}, 0.0),
        "z": Reading("A beats B.", {"best": "A"}, 0.2),
    }
    lines, reversed_ = finding_changes(fa, fb)
    assert reversed_ == 1
    assert [ln.split(":")[0] for ln in lines if ln.startswith("finding")] == ["finding x", "finding y"]
    assert lines[1] == '  first:  {"best": "A"}: A beats B by 3 %.'
    # other numbers, or another wording or list of conditions, with the same conclusion read the same
    same = Reading("A, ahead on x and y, by 3 %.", {"best": "A"}, 0.0)
    assert finding_changes({"x": same}, {"x": Reading("A leads on z by 7 %.", {"best": "A"}, 0.0)}) == ([], 0)
