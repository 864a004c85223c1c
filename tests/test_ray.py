"""The Ray runner on a real (local) Ray instance: same results as the local runner, a killed worker's job
is retried and resumes from its checkpoint; and the sweep command."""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import signal
import sys
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from gptd3.agents.jobs import tracking_jobs  # noqa: E402
from gptd3.agents.trackers import ResidualController  # noqa: E402
from gptd3.core.config import with_overrides  # noqa: E402
from gptd3.core.paths import Paths  # noqa: E402
from gptd3.evaluation import tracking_rollouts as tracking  # noqa: E402
from gptd3.evaluation.generalisation import grid_feasibility, grid_starts, grid_summary  # noqa: E402
from gptd3.evaluation.metrics import settled_fraction  # noqa: E402
from gptd3.evaluation.sweeps import plant_conditions  # noqa: E402
from gptd3.models.gp import load_models  # noqa: E402
from gptd3.models.predictor import FastGPPredictor  # noqa: E402
from gptd3.rl.runner import resolve_runner, run_jobs  # noqa: E402
from gptd3.rl.saved import content_digest, load_model  # noqa: E402
from gptd3.sweep import main as sweep_main  # noqa: E402
from gptd3.sweep import make_settings, parse_set, stage1_jobs  # noqa: E402

# Ray workers cannot import this test module: ship its functions (the killing validator) by value.
ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])


@pytest.fixture(scope="module")
def ray_instance():
    ray.init(num_cpus=2, include_dashboard=False, logging_level="WARNING")
    yield
    ray.shutdown()


def _fixed_dynamics(cfg):
    """Overrides that train in the GP mean without stage 03's choice of training dynamics (where the config
    has ``stage1.train_dynamics``, whose ``select`` reads that choice from an earlier stage-03 run)."""
    return {"stage1.train_dynamics": "mean"} if "train_dynamics" in type(cfg.stage1).model_fields else {}


def _smoke_jobs(smoke_cfg, gp_root, where: Path):
    """The smoke profile's stage-1 jobs (2 seeds x 600 steps), with models and checkpoints under ``where``."""
    cfg = with_overrides(smoke_cfg, _fixed_dynamics(smoke_cfg))
    return [
        dataclasses.replace(j, out_dir=where / "models", ckpt_dir=where / "ckpt")
        for j in tracking_jobs(cfg, Paths(gp_root))
    ]


def _same_results(a, b):
    assert content_digest(a.model_path) == content_digest(b.model_path)  # zip bytes carry time stamps
    ca, cb = (json.loads(j.curve_path.read_text()) for j in (a, b))
    assert ca["episode_return"] == cb["episode_return"] and ca["steps"] == cb["steps"]
    assert ca["validation"] == cb["validation"]


@pytest.fixture(scope="module")
def local_run(smoke_cfg, gp_root, tmp_path_factory):
    jobs = _smoke_jobs(smoke_cfg, gp_root, tmp_path_factory.mktemp("local"))
    return jobs, run_jobs(jobs, workers=1, runner="local")


def _timeless(summary):
    # what scheduling decides: the times, and how many seeds shared a batch (a seed's result does not depend on it)
    return {k: v for k, v in summary.items() if k not in ("wall_seconds", "steps_per_s", "batch")}


def test_ray_runner_matches_local(ray_instance, local_run, smoke_cfg, gp_root, tmp_path):
    local_jobs, local_out = local_run
    jobs = _smoke_jobs(smoke_cfg, gp_root, tmp_path)
    out = run_jobs(jobs, workers=2, runner="ray")
    assert [_timeless(s) for s in out] == [_timeless(s) for s in local_out]
    assert all(s["resumed_from"] == 0 and not s["reused"] for s in out)
    for a, b in zip(local_jobs, jobs, strict=True):
        _same_results(a, b)
        assert a.curve_path.read_bytes() == b.curve_path.read_bytes()  # same name, settings and fingerprint
    assert not list(tmp_path.glob("models/.*"))  # no temporary files left beside the outputs


def _die_once(marker: str, ckpt_dir: str, validate, model) -> float:
    """A validator that kills its own process once, the first time it runs after a checkpoint exists."""
    if not Path(marker).exists() and list(Path(ckpt_dir).glob("*/state.json")):
        Path(marker).write_text(str(os.getpid()))
        os.kill(os.getpid(), signal.SIGKILL)
    return validate(model)


def test_killed_worker_is_retried_from_its_checkpoint(ray_instance, local_run, smoke_cfg, gp_root, tmp_path):
    ref_job = local_run[0][0]
    job = _smoke_jobs(smoke_cfg, gp_root, tmp_path)[0]
    marker = tmp_path / "killed"
    job = dataclasses.replace(job, validate=functools.partial(_die_once, str(marker), str(job.ckpt_dir), job.validate))
    (summary,) = run_jobs([job], workers=1, runner="ray")
    assert marker.is_file()  # the first attempt died (at the final validation, after the checkpoint at 300)
    assert summary["resumed_from"] == smoke_cfg.stage1.checkpoint_every > 0
    _same_results(ref_job, job)


def test_runner_choice(monkeypatch):
    monkeypatch.delenv("GPTD3_RUNNER", raising=False)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    assert resolve_runner() == "local"
    monkeypatch.setenv("RAY_ADDRESS", "head:6379")
    assert resolve_runner() == "ray"
    monkeypatch.setenv("GPTD3_RUNNER", "local")
    assert resolve_runner() == "local" and resolve_runner("ray") == "ray"
    with pytest.raises(ValueError, match="expected one of: local, ray"):
        resolve_runner("slurm")


def test_parse_set():
    assert parse_set("stage1.reward.k_e=2,3.5") == ("stage1.reward.k_e", [2, 3.5])
    assert parse_set("stage1.td3.actor_hidden=[8,8],[16,16]") == ("stage1.td3.actor_hidden", [[8, 8], [16, 16]])


def test_every_setting_is_validated_on_the_profiles_scenarios(smoke_cfg):
    """A sweep over the training randomisation (or the validation set itself) still validates every setting
    on the profile's validation set (the one stage 03 chooses on); every other key follows the setting."""
    from gptd3.evaluation.sweeps import validation_config
    from gptd3.evaluation.validation import draw_scenarios

    axes = [
        ("stage1.randomisation.clockwise_fraction", [0.0, 1.0]),
        ("stage1.validation.seed", [1]),
        ("stage1.residual_bound", [0.1]),
    ]
    settings = make_settings(smoke_cfg, axes)
    for setting in settings:
        val = validation_config(setting, smoke_cfg)
        assert val.stage1.randomisation == smoke_cfg.stage1.randomisation
        assert val.stage1.validation == smoke_cfg.stage1.validation
        assert val.stage1.residual_bound == 0.1 == setting.cfg.stage1.residual_bound
    a, b = (draw_scenarios(validation_config(s, smoke_cfg)) for s in settings)
    assert a == b == draw_scenarios(smoke_cfg)  # the same scenarios, whatever the setting trained on
    assert draw_scenarios(settings[0].cfg) != a  # the setting's own set would differ (it moved the seed)


def test_sweep_seeds_are_the_stage_seeds(smoke_cfg, gp_root):
    """--seeds set on the jobs give the jobs stage 03 builds for those seeds (same fingerprints)."""
    cfg = with_overrides(smoke_cfg, _fixed_dynamics(smoke_cfg))
    (setting,) = make_settings(cfg, [])
    ours = stage1_jobs(setting, Paths(gp_root), "t", seeds=[1, 0])
    theirs = {j.seed: j for j in tracking_jobs(cfg, Paths(gp_root))}
    assert [j.name for j in ours] == ["td3_1_base_s1", "td3_1_base_s0"]
    for j in ours:
        assert dataclasses.replace(j, name=theirs[j.seed].name).fingerprint == theirs[j.seed].fingerprint


def test_sweep_cli(smoke_cfg, gp_root, capsys):
    args = ["--profile", "smoke", "--root", str(gp_root), "--runner", "local", "--workers", "1", "--name", "t"]
    fixed = [a for k, v in _fixed_dynamics(smoke_cfg).items() for a in ("--set", f"{k}={v}")]
    label = "total_steps=300" + "".join(f"_{k.rsplit('.', 1)[-1]}={v}" for k, v in _fixed_dynamics(smoke_cfg).items())
    rc = sweep_main([*args, "--seeds", "0,1", "--set", "stage1.total_steps=300", *fixed])
    assert rc == 0, capsys.readouterr().err
    out = Paths(gp_root).reports / "sweeps" / "t"
    s = json.loads((out / "summary.json").read_text())
    (setting,) = s["settings"]
    assert setting["label"] == label and setting["seeds"] == [0, 1]
    for start in ("origin", "untrained"):
        m = setting["starts"][start]
        lo, hi = m["iae_ci95"]
        assert lo <= m["iae_median"] <= hi
        assert len(m["settling_step_ci95"]) == 2
        assert {"settling_step", "settled", "iae"} <= set(setting["per_seed"][0][start])
    assert f"| {label} | origin |" in (out / "summary.md").read_text()
    # each seed on the validation scenarios of stage 03's selection, and the mean over seeds with its interval
    val = setting["validation"]
    fractions = [e["validation_settled_fraction"] for e in setting["per_seed"]]
    assert val["episodes"] == smoke_cfg.stage1.validation.scenarios and all(0 <= f <= 1 for f in fractions)
    assert val["settled_fraction_mean"] == pytest.approx(sum(fractions) / len(fractions))
    assert val["settled_fraction_ci95"][0] <= val["settled_fraction_mean"] <= val["settled_fraction_ci95"][1]
    # the seeds together, as stage 03 scores a family: the two-way interval and rliable's speed IQM
    lo, hi = val["settled_fraction_ci95_two_way"]
    assert 0 <= lo <= hi <= 1 and 0 <= val["speed_iqm"] <= 1
    assert val["speed_iqm_ci95"][0] <= val["speed_iqm_ci95"][1]
    assert "speed IQM" in (out / "summary.md").read_text()
    models = sorted(p.name for p in (gp_root / "models" / "sweeps" / "t" / label).glob("*.zip"))
    assert models == [f"td3_1_{label}_s0.zip", f"td3_1_{label}_s1.zip"]
    assert not (gp_root / "models" / "stage1").exists()  # never the pipeline's models

    capsys.readouterr()
    for bad, expected in [
        (["--set", "stage1.no_such_key=1"], "stage1.no_such_key: unknown key"),
        (["--set", "stage1.total_steps=abc"], "stage1.total_steps"),
        (["--stage", "stage9"], "stage9"),
        (["--set", "stage1.total_steps"], "expected key=value"),
        (["--family", "td3_9"], "td3_9"),
    ]:
        assert sweep_main([*args, *bad]) == 2
        err = capsys.readouterr().err.strip()
        assert expected in err and "\n" not in err and "Traceback" not in err, err


def test_sweep_models_are_one_dvc_output(smoke_cfg, gp_root, tmp_path, capsys):
    """In a DVC repository a sweep's models folder becomes one DVC-tracked output, its pointer named in the
    summary, and DVC sees it unchanged afterwards."""
    import shutil
    import subprocess

    import yaml

    root = tmp_path / "repo"
    shutil.copytree(gp_root / "models" / "gp", root / "models" / "gp")
    dvc = [sys.executable, "-m", "dvc"]
    env = os.environ | {"DVC_NO_ANALYTICS": "1"}
    subprocess.run([*dvc, "init", "--no-scm", "--quiet"], cwd=root, check=True, env=env)
    fixed = [a for k, v in _fixed_dynamics(smoke_cfg).items() for a in ("--set", f"{k}={v}")]
    args = ["--profile", "smoke", "--root", str(root), "--runner", "local", "--workers", "1", "--name", "d"]
    assert sweep_main([*args, "--seeds", "0", "--set", "stage1.total_steps=200", *fixed]) == 0, capsys.readouterr()
    summary = json.loads((root / "reports" / "sweeps" / "d" / "summary.json").read_text())
    assert summary["models_dvc"] == "models/sweeps/d.dvc"
    (out,) = yaml.safe_load((root / "models" / "sweeps" / "d.dvc").read_text())["outs"]
    files = [p for p in (root / "models" / "sweeps" / "d").rglob("*") if p.is_file()]
    assert out["path"] == "d" and out["md5"].endswith(".dir") and out["nfiles"] == len(files) >= 2
    status = subprocess.run([*dvc, "status", "--json"], cwd=root, env=env, capture_output=True, text=True, check=True)
    assert json.loads(status.stdout) == {}
    assert "tracked by DVC (`models/sweeps/d.dvc`)" in (root / "reports" / "sweeps" / "d" / "summary.md").read_text()


def test_sweep_trains_the_residual_family(smoke_cfg, gp_root, capsys):
    """--family td3_residual sweeps the residual TD3_1: its jobs are stage 03's residual jobs (same
    fingerprints), on the residual's seeds unless --seeds says otherwise."""
    cfg = with_overrides(smoke_cfg, _fixed_dynamics(smoke_cfg))
    (setting,) = make_settings(cfg, [])
    ours = stage1_jobs(setting, Paths(gp_root), "r", family="td3_residual")
    theirs = tracking_jobs(cfg, Paths(gp_root), "residual")
    assert [j.seed for j in ours] == list(cfg.stage1.variant_seeds)
    for a, b in zip(ours, theirs, strict=True):
        assert a.name == f"td3_residual_base_s{a.seed}"
        assert dataclasses.replace(a, name=b.name).fingerprint == b.fingerprint

    fixed = [a for k, v in _fixed_dynamics(smoke_cfg).items() for a in ("--set", f"{k}={v}")]
    args = ["--profile", "smoke", "--root", str(gp_root), "--runner", "local", "--workers", "1", "--name", "r"]
    rc = sweep_main(
        [*args, "--family", "td3_residual", "--seeds", "0", "--set", "stage1.total_steps=200", "--plant", *fixed]
    )
    assert rc == 0, capsys.readouterr().err
    s = json.loads((Paths(gp_root).reports / "sweeps" / "r" / "summary.json").read_text())
    assert s["family"] == "td3_residual" and [e["job"] for e in s["settings"][0]["per_seed"]][0].startswith(
        "td3_residual_"
    )
    md = (Paths(gp_root).reports / "sweeps" / "r" / "summary.md").read_text()
    assert "td3_residual" in md
    # --plant: every test condition of the true plant, per seed; the test starts agree with the evaluate
    # stage's own rollout of the same policy
    plant = s["settings"][0]["plant"]
    assert list(plant) == plant_conditions(cfg)
    assert all(len(v["per_seed"]) == 1 and 0 <= v["settled_fraction_mean"] <= 1 for v in plant.values())
    label = s["settings"][0]["label"]
    path = cfg.evaluate.grid.plant_paths[0]
    assert f"| {label} | {path} grid, feasible starts |" in md
    job = s["settings"][0]["per_seed"][0]["job"]
    model = Paths(gp_root).root / "models" / "sweeps" / "r" / label / f"{job}.zip"
    run_cfg = with_overrides(cfg, {"stage1.total_steps": 200})
    ctrl = ResidualController(load_model(model), job, run_cfg)
    predictor = FastGPPredictor(load_models(Paths(gp_root).gp_models))
    # the GP grid as the evaluate stage summarises it: every start rolled out, the feasible ones counted
    rows = tracking.evaluate(run_cfg, {"r": {job: ctrl}}, predictor, grid_starts(cfg), ("gp",), path, keep_traces=False)
    for r in rows:
        r["start"] = list(r["start"])
    feasible = {st: f["feasible"] for st, f in grid_feasibility(cfg, predictor, path, "gp").items()}
    grid = s["settings"][0]["grids"][path]
    assert grid["per_seed"] == [grid_summary(cfg, rows, feasible)["r"]["settled_fraction"]]
    assert f"| {label} | {path} |" in md
    rows = tracking.evaluate(run_cfg, {"r": {job: ctrl}}, predictor, backends=("plant",), keep_traces=False)
    for start in ("origin", "untrained"):
        steps = [r["settling_step"] for r in rows if r["start"] == start]
        assert plant[start]["per_seed"] == [settled_fraction(steps)]
