"""The pipeline's own promises: notebooks run headless in the smoke profile, dvc.yaml agrees with
params.yaml and with the code each stage imports, and source notebooks carry no outputs."""

from __future__ import annotations

import ast
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from gptd3.config import load_config

NOTEBOOKS = ["01_synthesize_data", "02_fit_gp", "03_train_stage1", "04_train_stage2", "05_evaluate"]


@pytest.fixture(scope="session")
def smoke_run(tmp_path_factory, repo):
    """Execute every notebook in order with papermill, smoke profile, into a temp root."""
    import papermill as pm

    root = tmp_path_factory.mktemp("pipeline")
    (root / "executed").mkdir()
    for name in NOTEBOOKS:
        pm.execute_notebook(
            str(repo / "notebooks" / f"{name}.ipynb"),
            str(root / "executed" / f"{name}.ipynb"),
            parameters={"params_path": str(repo / "params.yaml"), "profile": "smoke", "root": str(root)},
            kernel_name="python3",
            progress_bar=False,
            cwd=str(repo),
        )
    return root


def test_stage01_outputs(smoke_run):
    assert (smoke_run / "data" / "samples.csv").stat().st_size > 0
    assert (smoke_run / "data" / "test.csv").stat().st_size > 0
    assert (smoke_run / "reports" / "figures" / "data_samples.png").stat().st_size > 0
    assert json.loads((smoke_run / "data" / "config.json").read_text())["profile"] == "smoke"


def test_stage02_outputs(smoke_run):
    m = json.loads((smoke_run / "reports" / "metrics" / "gp.json").read_text())
    expect = {"mse_v", "mse_omega", "nmse_v", "nmse_omega", "noise_var_v", "noise_var_omega", "fit_seconds"}
    assert expect <= set(m)
    robot_keys = {
        "mse_v",
        "mse_omega",
        "nmse_v",
        "nmse_omega",
        "noise_var_v",
        "noise_var_omega",
        "coverage_2sigma_v",
        "coverage_2sigma_omega",
    }
    assert all(set(r) == robot_keys for r in m["per_robot"].values())
    assert m["profile"] == "smoke"
    for fig in ("gp_fig6", "gp_calibration"):
        assert (smoke_run / "reports" / "figures" / f"{fig}.png").stat().st_size > 0
    import torch

    assert torch.load(smoke_run / "models" / "gp" / "gp_models.pt", weights_only=True)


def test_stage03_outputs(smoke_run, smoke_cfg):
    m = json.loads((smoke_run / "reports" / "metrics" / "stage1.json").read_text())
    assert set(m["bound_steps"]) == {"origin", "untrained"}
    keys = {"settling_step_median", "settled_fraction", "settling_steps", "iae_median", "rmse_median", "reward_median"}
    for ctrl in ("pid", "kanayama", "td3_1"):
        for start in ("origin", "untrained"):
            for backend in ("gp", "plant"):
                assert keys <= set(m[ctrl][start][backend]), (ctrl, start, backend)
    n_seeds = len(smoke_cfg.stage1.seeds)
    assert len(m["td3_1"]["origin"]["gp"]["settling_steps"]) == n_seeds  # one run per seed
    assert len(m["pid"]["origin"]["gp"]["settling_steps"]) == 1  # deterministic: one run
    assert m["profile"] == "smoke"
    for seed in smoke_cfg.stage1.seeds:
        assert (smoke_run / "models" / "stage1" / f"td3_1_s{seed}.zip").is_file()
    for fig in ("stage1_fig7", "stage1_fig7_plant", "stage1_learning_curves"):
        assert (smoke_run / "reports" / "figures" / f"{fig}.png").stat().st_size > 0


def test_stage03_recording_reads_back(smoke_run, smoke_cfg):
    from gptd3.recording import RECORD_STRIDE_DEFAULT, read_back

    rows = read_back(smoke_run / "reports" / "recordings" / "stage1.rrd")
    n = smoke_cfg.scenario.episode_steps // RECORD_STRIDE_DEFAULT + 1
    assert rows["/world/leader"] == n
    robot = smoke_cfg.stage1.eval_robot
    for ctrl in ("pid", "kanayama", "td3_1_s0"):
        for run in ("origin/gp", "untrained/plant"):
            assert rows[f"/world/{run}/{ctrl}/{robot}"] == n
            assert rows[f"/world/{run}/{ctrl}/{robot}/heading"] == n
            assert rows[f"/metrics/error/{run}/{ctrl}"] == n
            assert rows[f"/metrics/reward/{run}/{ctrl}"] == smoke_cfg.scenario.control_steps
    assert rows["/world/origin/gp/target"] == n


def test_stage04_outputs(smoke_run, smoke_cfg):
    m = json.loads((smoke_run / "reports" / "metrics" / "stage2.json").read_text())
    for method in ("td3_1", "gptd3", "ddpg", "td3", "classical"):
        for backend in ("gp", "plant"):
            d = m[method][backend]
            assert {
                "total_reward_median",
                "total_reward",
                "mean_e_d",
                "mean_e_c",
                "mean_e_c_k960",
                "per_follower",
            } <= set(d)
            assert set(d["per_follower"]) == set(smoke_cfg.formation.slots_m)
    assert len(m["gptd3"]["gp"]["total_reward"]) == len(smoke_cfg.stage2.seeds)
    assert len(m["ddpg"]["gp"]["total_reward"]) == len(smoke_cfg.stage2.baseline_seeds)
    for backend in ("gp", "plant"):
        imp = m["improvement"][backend]
        assert {
            "total_reward_delta_median",
            "total_reward_delta_ci95",
            "e_c_reduction_pct_median",
            "e_c_reduction_pct_ci95",
        } <= set(imp)
        lo, hi = imp["e_c_reduction_pct_ci95"]
        assert lo <= imp["e_c_reduction_pct_median"] <= hi
    from gptd3.recording import read_back

    rows = read_back(smoke_run / "reports" / "recordings" / "stage2.rrd")
    assert "/world/gp/gptd3/follower_1" in rows and "/world/plant/classical/links" in rows
    assert "/metrics/e_c/gp/td3_1/follower_4" in rows


def test_stage05_outputs(smoke_run, smoke_cfg, paper_claim_ids):
    ev = json.loads((smoke_run / "reports" / "metrics" / "evaluate.json").read_text())
    ids = {c["id"] for c in ev["claims"]}
    assert paper_claim_ids <= ids
    for path in smoke_cfg.evaluate.paths:
        assert set(ev["generalisation"]["paths"][path]) == {"pid", "kanayama", "td3_1"}
    t = json.loads((smoke_run / "reports" / "metrics" / "timings.json").read_text())
    assert set(t) >= {"synthesize", "fit_gp", "train_stage1", "train_stage2", "evaluate", "total"}
    report = (smoke_run / "reports" / "REPORT.md").read_text()
    assert "GP fit MSE (Table 3)" in report and "figures/stage1_fig7.png" in report
    assert (smoke_run / "reports" / "recordings" / "evaluate.rrd").stat().st_size > 0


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


def _imports_of(path: Path, repo: Path) -> set[Path]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        mods = []
        if isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            mods = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        for m in mods:
            if m.split(".")[0] != "gptd3":
                continue
            parts = m.split(".")
            f = repo.joinpath(*parts).with_suffix(".py")
            pkg = repo.joinpath(*parts) / "__init__.py"
            for cand in (f, pkg):
                if cand.is_file():
                    out.add(cand)
            # importing gptd3.a.b runs every package __init__ on the way
            for i in range(1, len(parts)):
                init = repo.joinpath(*parts[:i]) / "__init__.py"
                if init.is_file():
                    out.add(init)
    return out


def _closure(start: set[Path], repo: Path) -> set[Path]:
    seen, todo = set(), list(start)
    while todo:
        p = todo.pop()
        if p in seen:
            continue
        seen.add(p)
        todo.extend(_imports_of(p, repo) - seen)
    return seen


def test_dvc_deps_cover_imported_code(repo):
    """Each stage depends on exactly the gptd3 modules its notebook imports (transitively)."""
    for name, stage in _dvc(repo)["stages"].items():
        deps = set(stage["deps"])
        nb = [d for d in deps if d.startswith("notebooks/")]
        assert len(nb) == 1, name
        code = "\n".join(
            "".join(c["source"]) for c in json.loads((repo / nb[0]).read_text())["cells"] if c["cell_type"] == "code"
        )
        tmp = repo / ".pytest_cache" / f"nb_{name}.py"
        tmp.parent.mkdir(exist_ok=True)
        tmp.write_text(code)
        needed = {str(p.relative_to(repo)) for p in _closure(_imports_of(tmp, repo), repo)}
        listed = {d for d in deps if d.startswith("gptd3/")}
        assert needed == listed, f"stage {name}: missing {sorted(needed - listed)}, extra {sorted(listed - needed)}"


def test_source_notebooks_have_no_outputs(repo):
    for nb in sorted((repo / "notebooks").glob("*.ipynb")):
        cells = json.loads(nb.read_text())["cells"]
        dirty = [c for c in cells if c["cell_type"] == "code" and (c.get("outputs") or c.get("execution_count"))]
        assert not dirty, f"{nb.name} has outputs: strip them before committing"
        tagged = [c for c in cells if "parameters" in c.get("metadata", {}).get("tags", [])]
        assert len(tagged) == 1, f"{nb.name} needs exactly one cell tagged 'parameters'"


def test_bad_params_file_fails_in_one_line(tmp_path, repo):
    """The notebook path: a bad params.yaml stops stage 01 with the key named in the error."""
    bad = tmp_path / "params.yaml"
    bad.write_text((repo / "params.yaml").read_text().replace("n_samples: 200", "n_samples: -5"))
    code = f"from gptd3.config import load_config; load_config({str(bad)!r})"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy())
    assert proc.returncode != 0
    assert "params.yaml: data.n_samples: expected an integer > 0, got -5" in proc.stderr.strip().splitlines()[-1]
