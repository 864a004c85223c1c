"""The pipeline's own promises: notebooks run headless in the smoke profile and show their figures,
dvc.yaml agrees with params.yaml and with the code each stage imports, source notebooks carry no
outputs, and bad input ends in one line."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from gptd3.core.config import load_config
from gptd3.core.paths import STAGES

NOTEBOOKS = list(STAGES.values())
EXPLORE = "00_explore"


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory, repo):
    """Execute every stage notebook in order with papermill, smoke profile, into a temp root, then the
    exploration notebook on the models they trained."""
    import papermill as pm

    root = tmp_path_factory.mktemp("pipeline")
    (root / "executed").mkdir()
    params = str(repo / "params.yaml")
    runs = [(name, {"params_path": params, "profile": "smoke", "root": str(root)}) for name in NOTEBOOKS]
    # then the exploration notebook, on the models the stages just trained
    runs.append((EXPLORE, {"params_path": params, "root": str(root), "workdir": str(root / "explore")}))
    for name, parameters in runs:
        pm.execute_notebook(
            str(repo / "notebooks" / f"{name}.ipynb"),
            str(root / "executed" / f"{name}.ipynb"),
            parameters=parameters,
            kernel_name="python3",
            progress_bar=False,
            cwd=str(repo / "notebooks"),
        )
    return root


def _metrics(root, name):
    return json.loads((root / "reports" / "metrics" / f"{name}.json").read_text())


def test_stage01_outputs(smoke_run):
    assert (smoke_run / "data" / "samples.csv").stat().st_size > 0
    assert (smoke_run / "data" / "test.csv").stat().st_size > 0
    assert json.loads((smoke_run / "data" / "config.json").read_text())["profile"] == "smoke"


def test_stage02_models_round_trip(smoke_run, smoke_cfg):
    """The saved GPs load back (weights only) and score exactly what gp.json says."""
    import pandas as pd

    from gptd3.models.gp import accuracy_metrics, load_models

    m = _metrics(smoke_run, "gp")
    assert m["profile"] == "smoke"
    models = load_models(smoke_run / "models" / "gp" / "gp_models.pt")
    assert list(models) == list(smoke_cfg.robot_names)
    again = accuracy_metrics(models, pd.read_csv(smoke_run / "data" / "test.csv"))
    for robot, row in m["per_robot"].items():
        assert again["per_robot"][robot] == pytest.approx(row, rel=1e-9), robot


def test_stage03_outputs(smoke_run, smoke_cfg):
    m = _metrics(smoke_run, "stage1")
    variants = [f"{f}_{v}" for f in ("td3_1", "td3_residual") for v in ("mean", "posterior", "randomised")]
    learned = ["td3_1", "td3_residual", *variants]
    assert m["families"] == ["pid", "kanayama", "mppi", *learned] and m["profile"] == "smoke"
    assert m["settle_dwell_s"] == smoke_cfg.scenario.settle_dwell_s
    keys = {"settling_step_median", "settled_fraction", "settling_steps", "iae_median", "rmse_median"}
    for ctrl in m["families"]:
        for start in ("origin", "untrained"):
            for backend in ("gp", "plant", "kinematic"):  # the physics plant and its kinematic counterpart
                assert keys <= set(m[ctrl][start][backend]), (ctrl, start, backend)
    n_seeds = len(smoke_cfg.stage1.seeds)
    assert len(m["td3_1"]["origin"]["gp"]["settling_steps"]) == n_seeds  # one run per seed
    assert len(m["td3_1"]["origin"]["plant"]["settling_steps"]) == n_seeds * smoke_cfg.stage1.eval_plant_episodes
    for fam in learned[1:]:  # the residual and the dynamics variants run on the variant seeds
        assert len(m[fam]["origin"]["gp"]["settling_steps"]) == len(smoke_cfg.stage1.variant_seeds), fam
    # each selected family's training dynamics, chosen on the validation set, with its numbers
    seed0 = smoke_cfg.stage1.variant_seeds[0]
    for key, fam in (("train_dynamics", "td3_1"), ("residual_dynamics", "td3_residual")):
        sel = m[key]
        assert sel["mode"] == "select" and sel["chosen"] == sel["best_on_validation"] == sel["ranking"][0]
        assert set(sel["variants"]) == set(sel["ranking"]) == {"mean", "posterior", "randomised"}
        for v, d in sel["variants"].items():
            assert list(d["per_run"]) == [f"{fam}_{v}_s{s}" for s in smoke_cfg.stage1.variant_seeds]
            assert d["ci95"][0] <= d["settled_fraction"] <= d["ci95"][1]
        chosen = smoke_run / "models" / "stage1" / "variants" / f"{fam}_{sel['chosen']}_s{seed0}.zip"
        default = smoke_run / "models" / "stage1" / f"{fam}_s{seed0}.zip"
        assert chosen.read_bytes() == default.read_bytes()  # the default of a variant seed is the chosen variant's
    vs = m["validation_set"]
    assert vs["n_scenarios"] == smoke_cfg.stage1.validation.scenarios == len(vs["scenarios"])
    assert vs["n_feasible"] + len(vs["infeasible"]) == vs["n_scenarios"]
    assert all(f["reach_bound_steps"] > 0 for per in m["feasibility"].values() for f in per.values())
    assert len(m["pid"]["origin"]["gp"]["settling_steps"]) == 1  # deterministic: one run
    assert len(m["mppi"]["origin"]["gp"]["settling_steps"]) == 1  # seeded per episode: one run
    assert len(m["mppi"]["origin"]["kinematic"]["settling_steps"]) == smoke_cfg.stage1.eval_plant_episodes


def test_stage03_recording_reads_back(smoke_run, smoke_cfg):
    from gptd3.viz.readback import read_back
    from gptd3.viz.recording import RECORD_STRIDE_DEFAULT

    rows = read_back(smoke_run / "reports" / "recordings" / "stage1.rrd")
    n = smoke_cfg.scenario.episode_steps // RECORD_STRIDE_DEFAULT + 1
    assert rows["/world/leader"] == n
    for ctrl in ("pid", "kanayama", "td3_1_s0"):
        for run in ("origin/gp", "untrained/plant"):
            assert rows[f"/world/{run}/{ctrl}"] == n
            assert rows[f"/world/{run}/{ctrl}/heading"] == n
            assert rows[f"/metrics/error/{run}/{ctrl}"] == n


@pytest.mark.parametrize("name", ["stage1", "stage2", "evaluate"])
def test_recordings_are_sound(smoke_run, name):
    """No entity logged twice, every robot has a body, every saved view shows something, at most six world
    views per tab, and robots are drawn at the Khepera's size."""
    from gptd3.viz.readback import check_recording, inspect_recording
    from gptd3.viz.recording import BODY_RADIUS_M

    path = smoke_run / "reports" / "recordings" / f"{name}.rrd"
    assert check_recording(path) == []
    rc = inspect_recording(path)
    world_views = [v for v in rc.views if v.get("class_identifier") == ["3D"]]
    plots = [v for v in rc.views if v.get("class_identifier") == ["TimeSeries"]]
    assert world_views and plots
    assert all(v["space_origin"] == ["world"] for v in world_views)
    assert BODY_RADIUS_M == pytest.approx(0.0275)
    assert all(
        any(c.startswith("Cylinders3D:") for c in comps)
        for e, comps in rc.components.items()
        if e.endswith(("/leader", "/follower_1")) and e.startswith("/world")
    )


def test_a_recording_with_a_duplicate_is_flagged(tmp_path):
    """The read-back check is not vacuous: a file with an entity logged twice and a view of nothing fails it."""
    import rerun as rr
    import rerun.blueprint as rrb

    from gptd3.viz.readback import check_recording

    path = tmp_path / "bad.rrd"
    rec = rr.RecordingStream("gptd3-test", send_properties=False)
    rec.save(path)
    for _ in range(2):
        rec.log("world/a/path", rr.LineStrips3D([[[0, 0, 0], [1, 1, 0]]]), static=True)
    rec.log("world/a/heading", rr.Arrows3D(vectors=[[1, 0, 0]]))
    rec.send_blueprint(rrb.Blueprint(rrb.Spatial3DView(origin="world", contents=["world/nothing/**"], name="empty")))
    rec.flush()
    rec.disconnect()
    problems = check_recording(path)
    assert "/world/a/path: logged statically 2 times" in problems
    assert "/world/a: a robot without a body" in problems
    assert "view 'empty': shows nothing" in problems


def test_stage04_outputs(smoke_run, smoke_cfg):
    from gptd3.evaluation.metrics import bootstrap_ci

    m = _metrics(smoke_run, "stage2")
    assert m["methods"] == ["td3_1", "gptd3", "ddpg", "td3", "classical"]
    for method in m["methods"]:
        for backend in ("gp", "plant", "kinematic"):
            d = m[method][backend]
            assert {"total_reward_median", "total_reward", "mean_e_c", "mean_e_c_k960", "per_follower"} <= set(d)
            assert {"contacts", "contact_s", "min_distance_m", "closest_m"} <= set(d)
            assert d["closest_m"] <= d["min_distance_m"]  # the closest over all episodes, the median of the runs'
            assert set(d["per_follower"]) == set(smoke_cfg.formation.slots_m)
        # on the physics plant bodies cannot pass through each other: never closer than a few mm of overlap
        assert m[method]["plant"]["closest_m"] > 2 * smoke_cfg.robot.body_radius_m - 0.005
    assert len(m["gptd3"]["gp"]["total_reward"]) == len(smoke_cfg.stage2.seeds)
    assert len(m["ddpg"]["gp"]["total_reward"]) == len(smoke_cfg.stage2.baseline_seeds)
    for backend in ("gp", "plant"):
        imp = m["improvement"][backend]
        # paired by seed: each delta is GPTD3's total reward minus TD3_1's on the same seed
        g, t = m["gptd3"][backend], m["td3_1"][backend]
        expect = [g["total_reward"][g["seeds"].index(s)] - t["total_reward"][t["seeds"].index(s)] for s in imp["seeds"]]
        assert imp["total_reward_delta"] == pytest.approx(expect, rel=1e-12)
        assert imp["e_c_reduction_pct_ci95"] == bootstrap_ci(imp["e_c_reduction_pct"])
    from gptd3.viz.readback import read_back

    rows = read_back(smoke_run / "reports" / "recordings" / "stage2.rrd")
    assert "/world/gp/gptd3/follower_1" in rows and "/world/plant/classical/links" in rows
    assert "/metrics/formation/gp/td3_1/e_d_follower_4" in rows and "/metrics/formation/gp/td3_1/e_c_mean" in rows


def test_stage06_adapt_outputs(smoke_run, smoke_cfg):
    from gptd3.evaluation.adapt import REFITS, recovery

    a = _metrics(smoke_run, "adapt")
    ad = smoke_cfg.adapt
    assert set(a["controllers"]) == set(ad.changes) == set(a["gp"])
    for label, per_f in a["controllers"].items():
        # N-independent controllers once, at N = 0; MPPI at every N; the adapted TD3_1 of every M > 0
        # exactly where adapt.finetune_at asks
        assert set(per_f["td3_1"]) == set(per_f["kanayama"]) == {"0"}
        assert set(per_f["mppi"]) == {str(n) for n in ad.new_samples}
        tuned = ad.finetune_at.get(label, ())
        assert {f for f in per_f if f.startswith("td3_1_m")} == (
            {f"td3_1_m{m}" for m in ad.finetune_steps if m} if tuned else set()
        )
        for m in ad.finetune_steps[1:] if tuned else ():
            assert set(per_f[f"td3_1_m{m}"]) == {str(n) for n in tuned}
            runs = per_f[f"td3_1_m{m}"][str(tuned[0])]["all"]["n_runs"]
            assert runs == len(smoke_cfg.stage1.seeds) * ad.eval_episodes * (2 + len(ad.paths))
        for n, b in a["gp"][label]["budgets"].items():
            assert b["chosen"] in REFITS and set(b["errors"]) == set(REFITS)
            assert (smoke_run / "models" / "adapt" / label / f"gp_n{n}.pt").is_file()
        r = recovery(a, label)
        assert len(r["grid"]) == sum(1 for n in tuned if n <= 100) * sum(1 for m in ad.finetune_steps if 0 < m <= 5000)
    assert set(ad.finetune_at) < set(ad.changes), "the smoke profile should also cover a change left un-tuned"
    assert (smoke_run / "reports" / "figures" / "adapt_data_efficiency.png").is_file()


def test_stage05_and_report_outputs(smoke_run, smoke_cfg):
    from gptd3.report.claims import PAPER_CLAIMS

    ev = _metrics(smoke_run, "evaluate")
    compared = ["pid", "kanayama", "mppi", "td3_1", "td3_residual"]
    n_starts = ev["generalisation"]["grid"]["n_starts"]
    for path in smoke_cfg.evaluate.paths:
        assert list(ev["generalisation"]["paths"][path]) == compared
    # the true-plant grid: every compared controller from every start, each noise run
    plant = ev["generalisation"]["plant"]
    g = smoke_cfg.evaluate.grid
    assert plant["backend"] == smoke_cfg.plant.backend and list(plant["paths"]) == list(g.plant_paths)
    for per in plant["paths"].values():
        assert list(per) == compared
        assert per["kanayama"]["n_runs"] == n_starts * g.plant_noise_runs
        assert per["td3_1"]["n_runs"] == n_starts * g.plant_noise_runs * len(smoke_cfg.stage1.seeds)
    reach = ev["reachability"]
    assert set(reach["paths"]) == {smoke_cfg.scenario.path, *smoke_cfg.evaluate.paths}
    assert 0 < reach["top_speed_m_s"]["gp"] and 0 < reach["top_speed_m_s"]["true_steady_state"]
    # every compared controller on the validation scenarios; the default TD3_1's seeds that the chosen
    # variant trained score exactly what they scored when the selection chose it (the same scenarios)
    val = ev["validation"]["families"]
    assert list(val) == ["pid", "kanayama", "mppi", "td3_1", "td3_residual"]
    assert all(d["n_runs"] == len(d["per_run"]) for d in val.values())
    for key, fam in (("train_dynamics", "td3_1"), ("residual_dynamics", "td3_residual")):
        sel = _metrics(smoke_run, "stage1")[key]
        for run, score in sel["variants"][sel["chosen"]]["per_run"].items():
            assert val[fam]["per_run"][run.replace(f"_{sel['chosen']}", "")] == score
    # rliable's scores beside the settled share, and each learned family against both classical baselines
    for d in val.values():
        lo, hi = d["speed_iqm_ci95"]
        assert 0 <= lo <= d["speed_iqm"] <= hi <= 1 and len(d["steps"]) == d["n_runs"]
    imp = ev["validation"]["improvement"]
    assert list(imp) == ["td3_1", "td3_residual"] and all(set(b) == {"kanayama", "mppi"} for b in imp.values())
    rob = ev["robustness"]["stage1"]
    assert set(rob) == {"noise", "change", "hardest"}
    assert set(rob["change"]) == set(smoke_cfg.evaluate.robustness.changes)
    claims = _metrics(smoke_run, "claims")["claims"]
    assert set(PAPER_CLAIMS) <= {c["id"] for c in claims}
    # every claim judged on the kinematic plant too; those that read no plant metric say so
    assert all(c["kinematic"] is not None for c in claims)
    assert {c["id"] for c in claims if c["kinematic"]["same"]} >= {"gp_mse", "td3_1_origin"}
    assert not any(c["kinematic"]["same"] for c in claims if c["id"] in ("td3_1_plant", "mppi_plant"))
    assert all(c["why_not"] for c in claims if c["held"] is False)  # every failed claim says what the numbers show
    # every claim judged on each seed set (one seed each at the smoke profile's two)
    assert all(set(c["seed_sets"]) == {"A", "B"} for c in claims)
    assert all(c["same_on_sets"] is None for c in claims if c["held"] is None)
    t = _metrics(smoke_run, "timings")
    assert set(t) >= {"synthesize", "fit_gp", "train_stage1", "train_stage2", "evaluate", "total"}
    report = (smoke_run / "reports" / "REPORT.md").read_text()
    assert "GP fit MSE (Table 3)" in report and "figures/stage1_fig7.png" in report
    assert "## The settling definition" in report
    assert "| same verdict on each seed set |" in report and "also judged on two seed sets" in report
    assert "### What TD3_1 trains in: the training-dynamics ablation" in report
    assert "### The training distribution: the validation scenarios" in report
    assert "### Can the robot keep up with the path?" in report
    assert (smoke_run / "reports" / "recordings" / "evaluate.rrd").stat().st_size > 0


def test_figure_cells_render_inline(smoke_run):
    """Every cell tagged `figure` shows a PNG in the executed notebook, and no cell prints a bare
    `<Figure size ...>` instead of the picture."""
    n_figures = 0
    for name in [*NOTEBOOKS, EXPLORE]:
        for cell in json.loads((smoke_run / "executed" / f"{name}.ipynb").read_text())["cells"]:
            if cell["cell_type"] != "code":
                continue
            data = [o.get("data", {}) for o in cell.get("outputs", [])]
            if "figure" in cell["metadata"].get("tags", []):
                assert any("image/png" in d for d in data), f"{name}: a figure cell has no image/png output"
                n_figures += 1
            for d in data:
                text = "".join(d.get("text/plain", ""))
                assert not (text.startswith("<Figure size") and "image/png" not in d), f"{name}: {text}"
    assert n_figures >= 14


def test_explore_notebook_shows_the_rerun_viewer(smoke_run):
    """00_explore embeds the Rerun viewer (a widget) and retrains into its workdir, not the models' root."""
    cells = json.loads((smoke_run / "executed" / f"{EXPLORE}.ipynb").read_text())["cells"]
    widgets = [
        o
        for c in cells
        for o in c.get("outputs", [])
        if "application/vnd.jupyter.widget-view+json" in o.get("data", {})
    ]
    assert widgets, "no Rerun viewer widget in the executed 00_explore notebook"
    assert (smoke_run / "explore" / "models" / "stage1" / "td3_1_s0.zip").is_file()
    assert not (smoke_run / "explore" / "reports").exists()


def _dvc(repo):
    return yaml.safe_load((repo / "dvc.yaml").read_text())


def _lookup(tree, dotted):
    node = tree
    for part in dotted.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def test_every_dvc_param_exists(repo):
    params = yaml.safe_load((repo / "params.yaml").read_text())
    for name, stage in _dvc(repo)["stages"].items():
        for p in stage.get("params", []):
            keys = [p] if isinstance(p, str) else [k for d in p.values() for k in d]
            for key in keys:
                assert _lookup(params, key), f"dvc.yaml stage {name}: param {key} not in params.yaml"
    load_config(repo / "params.yaml")  # and the file itself is valid


def test_dvc_stages_are_the_runner_stages(repo):
    stages = _dvc(repo)["stages"]
    assert list(stages) == list(STAGES)
    for name, stage in stages.items():
        assert stage["cmd"] == f"python -m gptd3.run {name}"
        assert f"notebooks/{STAGES[name]}.ipynb" in stage["deps"]


def test_dvc_code_deps_are_generated(repo):
    """Each stage depends on exactly the gptd3 modules its notebook and the runner import (`make dvc-deps`)."""
    from gptd3.core.codebase import rewrite_dvc_deps

    text = (repo / "dvc.yaml").read_text()
    assert rewrite_dvc_deps(text) == text, "dvc.yaml code deps are stale: run `make dvc-deps`"
    deps = _dvc(repo)["stages"]["train_stage1"]["deps"]
    assert "gptd3/rl/train.py" in deps and "gptd3/report/render.py" not in deps


def test_source_notebooks_have_no_outputs(repo):
    for nb in sorted((repo / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb.read_text())["cells"]
        dirty = [c for c in cells if c["cell_type"] == "code" and (c.get("outputs") or c.get("execution_count"))]
        assert not dirty, f"{nb.name} has outputs: strip them before committing"
        tagged = [c for c in cells if "parameters" in c.get("metadata", {}).get("tags", [])]
        assert len(tagged) == 1, f"{nb.name} needs exactly one cell tagged 'parameters'"


def _runner(args, cwd, env_extra=None):
    env = {**os.environ, **(env_extra or {})}
    env.pop("CI", None)
    return subprocess.run([sys.executable, "-m", "gptd3.run", *args], capture_output=True, text=True, cwd=cwd, env=env)


def test_bad_params_stop_the_stage_in_one_line(tmp_path, repo):
    """The runner path of every dvc.yaml stage: a bad params.yaml ends with one ConfigError line, before any
    kernel starts."""
    bad = tmp_path / "params.yaml"
    bad.write_text((repo / "params.yaml").read_text().replace("n_samples: 200", "n_samples: -5"))
    proc = _runner(["synthesize", "--params", str(bad), "--root", str(tmp_path)], cwd=repo)
    assert proc.returncode == 2
    last = proc.stderr.strip().splitlines()[-1]
    assert last == "ConfigError: params.yaml: data.n_samples: expected an integer > 0, got -5"
    assert "Traceback" not in proc.stderr and not (tmp_path / "reports").exists()


def test_a_failing_stage_ends_in_one_line_naming_the_fix(tmp_path, repo):
    """A stage whose inputs are missing fails in its notebook; the runner's last line names the error, the
    command that makes the input, and the executed notebook."""
    proc = _runner(["fit_gp", "--root", str(tmp_path), "--profile", "smoke"], cwd=repo)
    assert proc.returncode == 1
    last = proc.stderr.strip().splitlines()[-1]
    assert last.startswith("stage fit_gp failed: FileNotFoundError: ") and "samples.csv" in last
    assert "python -m gptd3.run synthesize" in last and "02_fit_gp.ipynb" in last
    assert not (tmp_path / "models").exists()  # nothing half-written for a later stage to trust


def test_gp_predictor_matches_the_saved_models(smoke_run):
    """The fast closed-form predictor the environments use equals GPyTorch's posterior on saved models."""
    from gptd3.models.gp import load_models
    from gptd3.models.predictor import FastGPPredictor

    models = load_models(smoke_run / "models" / "gp" / "gp_models.pt")
    fast = FastGPPredictor(models)
    u = np.random.default_rng(0).uniform(-50, 50, (len(models), 2))
    mine = fast.mean(u, fast.index(list(models)))
    for i, m in enumerate(models.values()):
        np.testing.assert_allclose(mine[i], m.predict(u[i : i + 1])[0][0], rtol=1e-8, atol=1e-10)
