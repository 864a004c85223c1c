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

NOTEBOOKS = ["01_synthesize_data", "02_fit_gp"]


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
