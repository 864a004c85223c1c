"""The committed report says exactly what the committed metrics say, and the claims are judged by their
records, not by hand."""

from __future__ import annotations

import copy
import dataclasses
import json
import re
from pathlib import Path

import jinja2
import pytest
from jinja2 import meta, nodes

from gptd3.core.config import load_config
from gptd3.report import environment
from gptd3.report import findings as fd
from gptd3.report import render as report
from gptd3.report.budget import load_sweeps
from gptd3.report.claims import CLAIMS, PAPER_CLAIMS, judge_all, judge_both
from gptd3.report.evaluation_findings import residual_finding
from gptd3.report.replication import replication
from gptd3.report.runs import STAGE_METRICS, Run, on_plant, seed_sets, set_seeds
from gptd3.stages.report import previous_claims


def _load(repo, name):
    return json.loads((repo / "reports" / "metrics" / f"{name}.json").read_text())


@pytest.fixture(scope="module")
def committed(repo):
    if not (repo / "reports" / "metrics" / "claims.json").is_file():
        pytest.fail("reports/metrics/claims.json is missing: run the default pipeline (dvc repro) and commit")
    out = {n: _load(repo, n) for n in (*STAGE_METRICS, "state_gp", "claims", "timings")}
    cfg = load_config(repo / "params.yaml", out["claims"]["profile"])
    out["run"] = Run(**{n: out[n] for n in STAGE_METRICS}, cfg=cfg, state_gp=out["state_gp"])
    return out


def test_report_matches_metrics(repo, committed):
    run, claims, timings = committed["run"], committed["claims"]["claims"], committed["timings"]
    previous = previous_claims()
    sweeps = load_sweeps(repo)
    assert (repo / "reports" / "REPORT.md").read_text() == report.render_report(
        run, claims, timings, previous, sweeps=sweeps
    )
    assert (repo / "reports" / "results.md").read_text() == report.render_results(run, claims, timings)
    assert timings == report.stage_timings(run)


@pytest.fixture(scope="module")
def contexts(repo, committed):
    """Each template -> the context the committed run renders it with, and the committed document."""
    run, claims, timings = committed["run"], committed["claims"]["claims"], committed["timings"]
    return {
        "results.md.j2": (report.results_context(run, claims, timings), repo / "reports" / "results.md"),
        "report.md.j2": (
            report.report_context(run, claims, timings, previous_claims(), sweeps=load_sweeps(repo)),
            repo / "reports" / "REPORT.md",
        ),
    }


def _template_names(template: str) -> set[str]:
    """The context names ``template`` and the templates it includes read (not those it sets itself)."""
    env = report.ENVIRONMENT
    tree = env.parse(env.loader.get_source(env, template)[0])
    targets = [a.target for a in tree.find_all(nodes.Assign)]  # `{% set name = ... %}`, `{% set a, b = ... %}`
    assigned = {n.name for t in targets for n in ([t] if isinstance(t, nodes.Name) else t.find_all(nodes.Name))}
    names = meta.find_undeclared_variables(tree) - assigned
    for included in meta.find_referenced_templates(tree):
        names |= _template_names(included)
    return names


def test_templates_read_exactly_their_context(contexts):
    """Every name a template reads is in its context, and every entry of the context is read."""
    for template, (context, _) in contexts.items():
        assert _template_names(template) == set(context), template
    assert set(contexts) <= {p.name for p in report.TEMPLATES.iterdir()}


def test_the_report_stage_depends_on_every_template(repo):
    """A template edit reruns the report stage: each one is a dep of it in dvc.yaml."""
    import yaml

    deps = yaml.safe_load((repo / "dvc.yaml").read_text())["stages"]["report"]["deps"]
    templates = sorted(str(p.relative_to(repo)) for p in report.TEMPLATES.glob("*.j2"))
    assert templates and set(templates) <= set(deps)


def test_a_missing_context_entry_fails_to_render(contexts):
    """A template renders the committed document from its context, and raises, not prints a blank, where
    an entry or a field of one is missing."""
    for template, (context, committed_text) in contexts.items():
        assert report.render(template, context) == committed_text.read_text()
        for key in context:
            with pytest.raises(jinja2.UndefinedError):
                report.render(template, {k: v for k, v in context.items() if k != key})
    context = contexts["report.md.j2"][0]
    dynamics = {k: v for k, v in context["dynamics"].items() if k != "turns"}
    with pytest.raises(jinja2.UndefinedError, match="turns"):
        report.render("report.md.j2", {**context, "dynamics": dynamics})


def test_claims_are_recomputed_from_stage_metrics(committed):
    """Every claim row is what its record gives on the stage metrics (nothing in claims.json was edited)."""
    assert judge_both(committed["run"]) == committed["claims"]["claims"]


def test_readme_shows_the_generated_results(repo, committed):
    readme = (repo / "README.md").read_text()
    m = re.search(r"<!-- results:start -->\n(.*?)<!-- results:end -->", readme, re.S)
    assert m, "README.md needs the generated results between <!-- results:start --> and <!-- results:end -->"
    assert m.group(1) == (repo / "reports" / "results.md").read_text()


def test_every_paper_claim_has_a_row(committed):
    ids = {c["id"] for c in committed["claims"]["claims"]}
    assert set(PAPER_CLAIMS) <= ids, f"missing claim rows: {sorted(set(PAPER_CLAIMS) - ids)}"
    assert committed["claims"]["profile"] == "default" and committed["stage1"]["profile"] == "default"
    assert len({c.id for c in CLAIMS}) == len(CLAIMS)


def test_the_committed_run_judges_every_claim(committed):
    """No claim drops out of the table for want of its metrics on the default run (its ``requires`` path
    resolves, also where a key holds a dot, as ``adapt.controllers.motor_one_0.7`` does)."""
    run = committed["run"]
    assert [c["id"] for c in judge_all(run)] == [c.id for c in CLAIMS]
    assert run.get("adapt.controllers.motor_one_0.7.mppi.0.origin.n_runs") > 0
    with pytest.raises(KeyError, match="no key 'motor_two'"):
        run.get("adapt.controllers.motor_two.mppi")
    # the adaptation runs on the true plant only: the kinematic column must not read "same"
    row = next(c for c in committed["claims"]["claims"] if c["id"] == "adapt_motor")
    assert row["kinematic"] == {"held": None, "ours": "not evaluated on the kinematic plant", "same": False}


def _with(run: Run, path: str, value) -> Run:
    """A copy of ``run`` with one metric replaced."""
    parts = path.split(".")
    data = {n: copy.deepcopy(getattr(run, n)) for n in STAGE_METRICS}
    node = data[parts[0]]
    for p in parts[1:-1]:
        node = node[p]
    node[parts[-1]] = value
    return Run(**data, cfg=run.cfg)


def _claim(run: Run, cid: str) -> dict:
    return next(c for c in judge_all(run) if c["id"] == cid)


def test_verdicts_follow_the_numbers(committed):
    """Moving a metric across a criterion flips the verdict, and the explanation follows the numbers."""
    run = committed["run"]
    fast = _with(run, "stage1.td3_1.origin.gp.settling_step_median", 600.0)
    fast = _with(fast, "stage1.td3_1.origin.gp.settled_fraction", 1.0)
    assert _claim(fast, "td3_1_origin")["held"] is True
    slow = _with(run, "stage1.td3_1.origin.gp.settling_step_median", 900.0)
    assert _claim(slow, "td3_1_origin")["held"] is False
    gp = copy.deepcopy(run.gp)
    for r in gp["per_robot"].values():  # every robot's GP well inside the noise ...
        r["mse_v"], r["mse_omega"] = 0.5 * r["noise_var_v"], 0.5 * r["noise_var_omega"]
    good_gp = Run(**{**{n: getattr(run, n) for n in STAGE_METRICS}, "gp": copy.deepcopy(gp)}, cfg=run.cfg)
    assert _claim(good_gp, "gp_mse")["held"] is True
    gp["per_robot"]["follower_2"]["mse_v"] = 2 * gp["per_robot"]["follower_2"]["noise_var_v"]  # ... but one
    bad_gp = Run(**{**{n: getattr(run, n) for n in STAGE_METRICS}, "gp": gp}, cfg=run.cfg)
    row = _claim(bad_gp, "gp_mse")
    assert row["held"] is False and "follower_2 (v, 2.00 × the noise variance)" in row["why_not"]
    assert _claim(run, "kanayama")["held"] is None


def test_kinematic_column_reads_the_kinematic_metrics(committed):
    """The second column judges the same claims with every true-plant metric replaced by its kinematic one."""
    from gptd3.report.render import plant_change_text

    run = committed["run"]
    alt = on_plant(run)
    assert alt.stage1["td3_1"]["origin"]["plant"] == run.stage1["td3_1"]["origin"]["kinematic"]
    assert alt.stage2["improvement"]["plant"] == run.stage2["improvement"]["kinematic"]
    assert alt.stage1["td3_1"]["origin"]["gp"] == run.stage1["td3_1"]["origin"]["gp"]
    rows = {c["id"]: c for c in judge_both(run)}
    assert rows["gp_mse"]["kinematic"]["same"] and not rows["td3_1_plant"]["kinematic"]["same"]
    # a claim whose verdict differs between the plants is named in the generated sentence
    flipped = copy.deepcopy(list(rows.values()))
    for c in flipped:
        if c["id"] == "td3_1_plant":
            c["kinematic"]["held"] = not c["held"]
    text = plant_change_text(flipped, "mujoco")
    assert "Verdicts that differ between the plants" in text and rows["td3_1_plant"]["claim"] in text


def _text(finding, run: Run) -> str:
    """The bullet of ``finding`` on ``run``, without its stability."""
    return fd.bullet(finding, finding(run))


def test_residual_finding_pairs_seeds_and_only_concludes_on_agreement():
    with_action = {"seeds": [0, 1, 2, 3], "e_c_reduction_pct": [13.0, 21.0, 1.5, 99.0]}
    mixed = {"seeds": [0, 1, 2], "e_c_reduction_pct": [10.0, 17.0, 2.5]}
    f = residual_finding(with_action, mixed)
    text = fd.bullet(fd.residual, f)
    # seed 3 has no counterpart, so it must not enter the median (13.0, not 17.0)
    assert "median 13.0 % with" in text and "10.0 % without" in text
    assert "+3.0, +4.0, -1.0 percentage points" in text
    assert "3 seeds do not settle the question" in text and f.conclusion == {"better_on_every_seed": None}
    worse = {"seeds": [0, 1, 2], "e_c_reduction_pct": [10.0, 17.0, 0.5]}
    f = residual_finding(with_action, worse)
    assert f.conclusion == {"better_on_every_seed": "with"}
    assert "with the action input TD3_2 does better on every seed" in fd.bullet(fd.residual, f)
    better = {"seeds": [0, 1], "e_c_reduction_pct": [14.0, 22.0]}
    f = residual_finding(with_action, better)
    assert "without the action input TD3_2 does better on every seed" in fd.bullet(fd.residual, f)
    # a redraw (or a seed set) that keeps no seed both variants ran cannot be read, not "better on every seed"
    none = {"seeds": [5], "e_c_reduction_pct": [1.0]}
    with pytest.raises(ValueError, match="residual: no seed trained both"):
        residual_finding(with_action, none)


def _without_speed_scores(run: Run) -> Run:
    """``run`` as a run from before rliable's speed scores: no IQM per family, no probability of improvement."""
    for d in run.evaluate["validation"]["families"].values():
        d.pop("speed_iqm", None)
        d.pop("speed_iqm_ci95", None)
    run.evaluate["validation"].pop("improvement", None)
    return run


def test_validation_finding_is_worded_by_the_numbers(committed):
    run = _without_speed_scores(copy.deepcopy(committed["run"]))
    fams = run.evaluate["validation"]["families"]
    assert _text(fd.validation, run).count("%") == len(fams)
    fams["kanayama"]["settled_fraction"], fams["td3_residual"]["settled_fraction"] = 0.25, 0.75
    text = _text(fd.validation, run)
    assert "settles 50 points more often than Kanayama alone" in text
    fams["td3_residual"]["settled_fraction"] = 0.0
    assert "settles 25 points less often than Kanayama alone" in _text(fd.validation, run)
    assert fd.validation(run).conclusion["correction"] == "less"
    fams["mppi"]["settled_fraction"] = 1.0
    assert "Most often settled: mppi." in _text(fd.validation, run)
    assert fd.validation(run).conclusion["most_settled"] == "mppi"


def test_reachability_finding_is_worded_by_the_numbers(committed):
    """The keeping-up finding names a path only when its outrun bound exceeds the tolerance, says whether
    the true robot keeps up, and words the Kanayama / MPPI comparison on the plant by its sign."""
    run = copy.deepcopy(committed["run"])
    reach, plant = run.evaluate["reachability"], run.evaluate["generalisation"]["plant"]["paths"]
    tol = reach["settle_tol_m"]
    f8 = reach["paths"]["figure_eight"]
    f8["gp"]["lag_bound_m"], f8["true_steady_state"]["lag_bound_m"] = 2 * tol, 0.0
    plant["figure_eight"]["kanayama"]["settled_fraction"] = 1.0
    plant["figure_eight"]["mppi"]["settled_fraction"] = 0.25
    text = _text(fd.reachability, run)
    assert f"opens a gap of {200 * tol:.1f} cm" in text and "the true robot keeps up with it." in text
    assert "kanayama settles more often than mppi (100% against 25%)" in text
    plant["figure_eight"]["mppi"]["settled_fraction"] = 1.0
    assert "settles more often than" not in _text(fd.reachability, run)
    f8["true_steady_state"]["lag_bound_m"] = 3 * tol
    assert f"even the true robot falls {300 * tol:.1f} cm behind" in _text(fd.reachability, run)
    for d in reach["paths"].values():
        d["gp"]["lag_bound_m"] = tol  # at the tolerance: no path is named
    assert "target reaches" not in _text(fd.reachability, run)


def test_undecided_findings_name_the_seeds_they_rest_on(committed):
    """ "Undecided at N seeds" counts the seeds the finding compares, not always the default TD3_1's."""
    run = committed["run"]
    ab = run.cfg.evaluate.ablations
    assert fd.seeds_of(fd.residual, run) == f"{len(ab.no_action_seeds)} paired TD3_2 seeds"
    assert fd.seeds_of(fd.value_of_gp, run).endswith(f"and {len(ab.nominal_seeds)} nominal-model TD3_1 seeds")
    assert fd.seeds_of(fd.kanayama_vs_td3_1, run) == f"{len(run.stage1['seeds'])} TD3_1 seeds"
    assert all(re.match(r"\d+ ", fd.seeds_of(f, run)) for f in fd.FINDINGS)


def test_an_unstable_finding_is_worded_as_undecided(committed):
    """Above the threshold a finding's bullet says it is undecided at the seeds it rests on, not a conclusion."""
    run = committed["run"]
    f = fd.value_of_gp(run)
    plain = fd.bullet(fd.value_of_gp, f)
    stable = fd.bullet(fd.value_of_gp, f, fd.stability(0.05, "6 TD3_1 seeds"))
    assert stable.startswith(plain) and stable.endswith("*(Its reading holds in 95% of seed redraws.)*")
    shaky = fd.bullet(fd.value_of_gp, f, fd.stability(0.35, "6 TD3_1 seeds"))
    assert shaky.startswith("* **The value of the GP model: undecided at 6 TD3_1 seeds.** Its reading changes in 35%")
    assert "not a conclusion: On the true plant" in shaky


def test_a_findings_stability_compares_conclusions_not_text(committed):
    """A redraw that changes which change hurts TD3_1 most, or the list of metrics where TD3_1 beats Kanayama,
    changes those findings' text but not what they conclude, so it does not flip them; a redraw on which TD3_1
    beats Kanayama nowhere does."""
    run = committed["run"]
    changes = run.evaluate["robustness"]["stage1"]["change"]
    assert fd.robustness(run).facts["rows"][3]["worst_change"] == "motor_both_0.7"
    moved = copy.deepcopy(run)
    for label, d in moved.evaluate["robustness"]["stage1"]["change"].items():
        d["kanayama"]["origin"]["settled_fraction"] = d["kanayama"]["untrained"]["settled_fraction"] = 0.0
        if label == "motor_one_0.7":
            d["td3_1"]["origin"]["settled_fraction"] = d["td3_1"]["untrained"]["settled_fraction"] = 0.0
    assert fd.robustness(moved).facts["rows"][3]["worst_change"] == "motor_one_0.7"
    assert fd.robustness(moved).conclusion == fd.robustness(run).conclusion
    was, now = (fd.learned_vs_kanayama(r).facts["rows"][0]["better"]["conditions"] for r in (run, moved))
    assert [w["label"] for w in was] != [w["label"] for w in now] and was and now
    for finding in (fd.robustness, fd.learned_vs_kanayama):
        assert fd.bullet(finding, finding(run)) != fd.bullet(finding, finding(moved))
        assert fd.readings(run, [moved])[finding].flip == 0.0
    beaten = copy.deepcopy(run)
    for d in beaten.evaluate["robustness"]["stage1"]["change"].values():
        d["td3_1"]["origin"]["settled_fraction"] = d["td3_1"]["untrained"]["settled_fraction"] = 0.0
    assert fd.learned_vs_kanayama(beaten).conclusion["better_somewhere"]["td3_1"] is False
    assert "td3_1: median settling" in fd.bullet(fd.learned_vs_kanayama, fd.learned_vs_kanayama(beaten))
    assert fd.readings(run, [beaten])[fd.learned_vs_kanayama].flip == 1.0
    assert set(changes) == set(beaten.evaluate["robustness"]["stage1"]["change"])
    assert not hasattr(fd, "wording")  # no reading of a finding is taken from its text


ARITHMETIC = (nodes.Add, nodes.Sub, nodes.Mul, nodes.Div, nodes.FloorDiv, nodes.Mod, nodes.Pow, nodes.Neg)
"""What a template must not compute: every number it shows comes computed in its context."""
ORDERING = {"lt", "gt", "lteq", "gteq"}
"""Comparisons of numbers that decide a wording: computed in Python (a flag or a label), not in a template."""
JINJA_FORMATS = {"join", "map", "list", "length", "first", "last", "replace", "upper", "lower", "trim", "format"}
"""Jinja's own filters a template may use: joining, listing, counting and formatting words (``lower`` is the
report's reduction wording, :func:`gptd3.report.environment.lower`); no ``sum``, ``min``, ``max``, ``sort``,
``unique``, ``select`` or ``round``."""


def test_templates_compute_nothing():
    """Every template parses into lookups, loops, conditions and formats only: no arithmetic, no ordering
    comparison, no filter outside the formats (``map`` only of an attribute or a format)."""
    env = report.ENVIRONMENT
    formats = set(environment.FILTERS) | JINJA_FORMATS
    for path in sorted(report.TEMPLATES.glob("*.j2")):
        tree = env.parse(path.read_text())
        where = f"{path.name}, line"
        for node in tree.find_all(ARITHMETIC):
            pytest.fail(f"{where} {node.lineno}: arithmetic ({type(node).__name__})")
        for node in tree.find_all(nodes.Compare):
            bad = [op.op for op in node.ops if op.op in ORDERING]
            assert not bad, f"{where} {node.lineno}: an ordering comparison ({bad})"
        for node in tree.find_all(nodes.Filter):
            assert node.name in formats, f"{where} {node.lineno}: filter {node.name!r} computes"
            if node.name == "map" and node.args:
                name = node.args[0]
                assert isinstance(name, nodes.Const) and name.value in formats, f"{where} {node.lineno}: map computes"


def test_one_environment_built_in_one_place():
    """The templates' environment has exactly the formats :func:`gptd3.report.environment.build_environment`
    gives it, whatever report modules were imported, and no module of the report adds to it."""
    import gptd3.report.tables  # noqa: F401  (every report module is imported)

    fresh = environment.build_environment()
    assert report.ENVIRONMENT is environment.ENVIRONMENT
    assert report.ENVIRONMENT.filters == fresh.filters and report.ENVIRONMENT.globals == fresh.globals
    assert set(fresh.filters) == set(jinja2.Environment().filters) | set(environment.FILTERS)
    for path in sorted((Path(environment.__file__).parent).glob("*.py")):
        text = path.read_text()
        assert ".filters" not in text.replace("env.filters.update(FILTERS)", ""), path.name
        assert ".globals" not in text, path.name


def test_report_modules_stay_short():
    for path in sorted((Path(environment.__file__).parent).glob("*.py")):
        assert len(path.read_text().splitlines()) <= 450, f"{path.name}: split it"


def test_a_claim_whose_seed_sets_disagree_says_no(committed):
    """The column "same verdict on each seed set" reads each set's verdict: set B with a GP worse than its noise
    flips the GP claim there, and only there; the seed sets then contradict a decided verdict the bootstrap did
    not expect to move, so the report trusts the seed sets."""
    run = committed["run"]
    worse = {**run.gp, "per_robot": {n: {**r, "mse_v": 10 * r["noise_var_v"]} for n, r in run.gp["per_robot"].items()}}
    sets = {"A": run, "B": dataclasses.replace(run, gp=worse)}
    rows = judge_both(run, [], sets)
    gp = next(r for r in rows if r["id"] == "gp_mse")
    assert gp["seed_sets"] == {"A": True, "B": False} and gp["same_on_sets"] is False
    assert all(r["same_on_sets"] is not False for r in rows if r["id"] != "gp_mse")
    table = report.claims_markdown(rows)
    assert "| same verdict on each seed set |" in table
    assert "| no (held on A, **not held** on B) |" in next(line for line in table.splitlines() if gp["claim"] in line)
    rep = replication(rows, {}, run)
    assert rep["contradicted"] == [gp["claim"]] and rep["expected"] == 0 and rep["trust"] == "seed sets"
    text = environment.macros("claims.md.j2").replication(rep)
    assert "set B contradicts set A on 1 (" in text and "trust the seed sets" in text


def test_the_seed_sets_split_each_familys_seeds_in_halves(committed):
    run = committed["run"]
    sets = seed_sets(run)
    seeds = run.stage1["seeds"]
    half = len(seeds) // 2
    for w, names in (("A", seeds[:half]), ("B", seeds[half:])):
        runs = sets[w].stage1["td3_1"]["origin"]["gp"]["runs"]
        assert runs == [f"td3_1_s{s}" for s in names]
    assert set_seeds([0, 1]) == {"A": [0], "B": [1]} and set_seeds(list(range(20)))["B"] == list(range(10, 20))


def test_the_validation_finding_states_rliables_scores_where_the_run_has_them(committed):
    run = _without_speed_scores(copy.deepcopy(committed["run"]))
    assert "Speed score" not in _text(fd.validation, run)  # a run from before the speed score
    fams = run.evaluate["validation"]["families"]
    for i, d in enumerate(fams.values()):
        d["speed_iqm"], d["speed_iqm_ci95"] = 0.1 * i, [0.1 * i - 0.05, 0.1 * i + 0.05]
    run.evaluate["validation"]["improvement"] = {"td3_1": {"kanayama": {"speed": 0.25}, "mppi": {"speed": 0.8}}}
    f = fd.validation(run)
    assert f.conclusion["fastest"] == list(fams)[-1]
    text = _text(fd.validation, run)
    assert f"highest: {list(fams)[-1]}" in text and "td3_1 over Kanayama 25%, td3_1 over GP-MPPI 80%" in text


def _chassis_metrics(min_load: float) -> dict:
    """A stage-01 ``motor_response`` of the chassis layout: two chassis, one motor model, two robots."""
    m = {
        "hold_bias_v": 0.04,
        "hold_bias_omega": 0.06,
        "rise_s": 0.05,
        "reversal_s": 0.078,
        "peak_accel_m_s2": 9.0,
        "min_tyre_load_frac": 0.0,
        "min_tyre_load_static": min_load,
        "unloaded_s": 0.08,
        "peak_pitch_deg": 7.0,
        "unloaded_share_random": 0.13,
        "min_tyre_load_random": min_load,
        "peak_pitch_random_deg": 7.4,
        "steady_vs_kinematic_v": 0.001,
        "steady_vs_kinematic_omega": 0.002,
    }
    held = {**m, "min_tyre_load_static": 0.5, "min_tyre_load_random": 0.4, "unloaded_s": 0.0}
    return {
        "webots": {"webots": {"leader": m, "follower_1": {**m, "rise_s": 0.06}}},
        "casters": {"webots": {"leader": held, "follower_1": held}},
    }


def test_the_motors_table_has_a_row_per_chassis_and_words_the_tyre_target(committed):
    from gptd3.report import tables

    run = committed["run"]
    data = {**run.data, "chassis": "webots", "motor_response": _chassis_metrics(0.0)}
    out = tables.motors(Run(**{**{n: getattr(run, n) for n in STAGE_METRICS}, "data": data}, cfg=run.cfg))
    assert [(r["chassis"], r["robot"], r["this_run"]) for r in out["rows"]] == [
        ("webots", "leader", run.cfg.plant.motors == "webots"),
        ("webots", "follower_1", run.cfg.plant.motors == "webots"),
        ("casters", "leader", False),
        ("casters", "follower_1", False),
    ]
    webots, casters = out["worst"]
    assert not webots["tyres_held"] and casters["tyres_held"]
    assert webots["rise_s"] == 0.05 and webots["nominal"] == "leader"  # the leader, not the slowest robot
    assert webots["step_unloaded_ms"] == 80.0 and webots["random_unloaded_pct"] == 13.0
    # The committed run measured both chassis (a run from before the chassis dimension: the casters robot alone).
    both = "chassis" in run.data
    assert {r["chassis"] for r in tables.motors(run)["rows"]} == ({"webots", "casters"} if both else {"casters"})


def test_seeds_to_decide_follows_its_normal_model():
    """A reading whose statistic sits d from its threshold flips on a redraw of n seeds with probability
    Phi(-d sqrt(n) / s); the factor seeds_to_decide gives brings that down to UNDECIDED_ABOVE exactly."""
    from statistics import NormalDist

    from gptd3.report.runs import SEED_FACTOR_CAP, UNDECIDED_ABOVE, seeds_to_decide

    phi = NormalDist().cdf
    d, s, n = 0.2, 1.0, 10
    flip = phi(-d * n**0.5 / s)
    k = seeds_to_decide(flip)
    assert not k["beyond"] and k["factor"] > 1
    assert phi(-d * (n * k["factor"]) ** 0.5 / s) == pytest.approx(UNDECIDED_ABOVE)
    assert seeds_to_decide(UNDECIDED_ABOVE) is None and seeds_to_decide(None) is None
    assert seeds_to_decide(0.5) == {"factor": SEED_FACTOR_CAP, "beyond": True}
    assert seeds_to_decide(0.2)["factor"] < seeds_to_decide(0.3)["factor"]  # nearer a coin toss, more seeds


def test_an_undecided_claim_says_how_many_seeds_would_decide_it():
    from gptd3.report.environment import macros

    row = {"held": True, "decided": False, "to_decide": {"factor": 2.3186, "beyond": False}}
    text = str(macros("claims.md.j2").judged(row, "6 seeds"))
    assert text == "undecided at 6 seeds (held on these; about 2.3× these seeds would decide it)"
    row["to_decide"] = {"factor": 20.0, "beyond": True}
    assert "more than 20× these seeds would be needed" in str(macros("claims.md.j2").judged(row, "6 seeds"))
