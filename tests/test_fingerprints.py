"""Training fingerprints see what a job reads and runs, and nothing else.

A job's fingerprint (:attr:`gptd3.rl.train.TrainJob.fingerprint`) decides whether a finished checkpoint is
reused. In one direction: a docstring, a comment, a module moved to another folder, and an edit of a config
section the job does not read leave every fingerprint as it is. In the other: an edit of the reward, a
network size, or a GP refit moves exactly the fingerprints of the jobs that depend on it.

The code side is checked on a copy of the package that :mod:`gptd3.core.codebase` reads the source from.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
import torch

from gptd3.agents import jobs
from gptd3.agents.jobs import FORMATION_LEARNERS, TRACKING_VARIANTS, formation_jobs, td3_1_path, tracking_jobs
from gptd3.core import codebase
from gptd3.core.config import with_overrides
from gptd3.core.io import write_json
from gptd3.core.paths import Paths

PACKAGE = Path(__file__).resolve().parents[1] / "gptd3"


def _write_gp(path: Path, value: float) -> None:
    """A stand-in GP file: its tensors are what the jobs' content digest reads."""
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save({"follower_1": {"w": torch.full((3,), value)}}, path)


@pytest.fixture()
def run(tmp_path, cfg, monkeypatch):
    """The paths of a run with a GP file, the TD3_1 models TD3_2 builds on and the stage-03 selection."""
    paths = Paths(tmp_path / "run")
    _write_gp(paths.gp_models, 1.0)
    for seed in {*cfg.stage2.seeds, *cfg.evaluate.ablations.no_action_seeds}:
        td3_1_path(paths, seed).parent.mkdir(parents=True, exist_ok=True)
        torch.save({"actor": torch.zeros(2)}, td3_1_path(paths, seed))
    write_json(jobs.selection_path(paths), {"td3_1": {"chosen": "mean"}, "td3_residual": {"chosen": "mean"}})
    return paths


@pytest.fixture()
def package_copy(tmp_path, monkeypatch):
    """A copy of the package whose source the fingerprints read (edit it freely)."""
    copy = tmp_path / "src"
    shutil.copytree(PACKAGE, copy / "gptd3", ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(codebase, "REPO", copy)
    return copy / "gptd3"


def fingerprints(cfg, paths) -> dict[str, str]:
    """Every training job's fingerprint (each TD3_1 variant, TD3_2 and the other formation learners), from
    fresh jobs (a job computes its fingerprint once)."""
    out = [j for v in TRACKING_VARIANTS for j in tracking_jobs(cfg, paths, v)]
    out += [j for m in FORMATION_LEARNERS for j in formation_jobs(cfg, paths, m)]
    return {j.name: j.fingerprint for j in out}


def moved(before: dict[str, str], after: dict[str, str]) -> set[str]:
    assert after.keys() == before.keys()
    return {n for n in before if after[n] != before[n]}


def tracking(fps: dict[str, str]) -> set[str]:
    return {n for n in fps if n.startswith(("td3_1", "td3_residual"))}


def _edit(f: Path, old: str, new: str) -> None:
    text = f.read_text()
    assert old in text, f"{f}: {old!r}"
    f.write_text(text.replace(old, new, 1))


def test_docstrings_comments_and_moves_leave_every_fingerprint(cfg, run, package_copy):
    src = package_copy
    before = fingerprints(cfg, run)
    rewards = src / "envs" / "rewards.py"
    _edit(rewards, '"""', '"""A reworded docstring. ')  # the module's docstring
    _edit(rewards, ':\n    """', ':\n    """A reworded function docstring. ')  # the first function's
    _edit(src / "rl" / "train.py", "\nimport ", "\n# a comment\nimport ")
    # move envs/rewards.py to robot/rewards.py, as a reorganisation would, imports rewritten
    shutil.move(rewards, src / "robot" / "rewards.py")
    for f in src.rglob("*.py"):
        text = f.read_text()
        new = text.replace("gptd3.envs.rewards", "gptd3.robot.rewards").replace(
            "from gptd3.envs import rewards", "from gptd3.robot import rewards"
        )
        if new != text:
            f.write_text(new)
    assert "gptd3/robot/rewards.py" in {
        str(p.relative_to(src.parent)) for p in codebase.import_closure(["gptd3.envs.tracking"])
    }
    assert fingerprints(cfg, run) == before


def test_code_edits_move_the_jobs_that_run_the_code(cfg, run, package_copy):
    src = package_copy
    before = fingerprints(cfg, run)
    _edit(src / "control" / "mppi.py", "\n\n\nclass ", "\n\n\n_EDIT = 1\n\n\nclass ")  # no job runs the planner
    _edit(src / "agents" / "trackers.py", "\n\n\ndef ", "\n\n\n_EDIT = 1\n\n\ndef ")  # nor the table of families
    assert fingerprints(cfg, run) == before
    _edit(src / "envs" / "formation.py", "\n\n\nclass ", "\n\n\n_EDIT = 1\n\n\nclass ")
    after = fingerprints(cfg, run)
    assert moved(before, after) == set(before) - tracking(before)  # the formation learners, no TD3_1
    _edit(src / "envs" / "rewards.py", "\n\n\ndef ", "\n\n\n_EDIT = 1\n\n\ndef ")
    assert moved(after, fingerprints(cfg, run)) == set(before)  # every job's environment computes a reward


def test_an_edit_of_what_a_job_does_not_read_leaves_it(cfg, run):
    before = fingerprints(cfg, run)
    for key, value in [
        ("adapt.test_grid_n", 7),
        ("evaluate.grid.n", 3),
        ("baselines.pid.kp", [10.0, 4.0]),
        ("baselines.mppi.samples", 64),
        ("state_gp.bootstrap", 50),
        ("plant.speed_noise_frac", 0.05),  # the GP-trained jobs see the plant only through the fitted GPs
        ("data.n_samples", 50),  # likewise
        ("gp.iterations", 10),  # likewise: a refit moves them (below), the setting alone does not
        ("scenario.settle_dwell_s", 4.0),  # evaluation only
    ]:
        assert fingerprints(with_overrides(cfg, {key: value}), run) == before, key


def test_an_edit_of_what_a_job_reads_moves_exactly_those_jobs(cfg, run):
    before = fingerprints(cfg, run)
    every, stage1 = set(before), tracking(before)
    residual = {n for n in before if n.startswith("td3_residual")}
    nominal = {n for n in before if n.startswith("td3_1_nominal")}
    for key, value, want in [
        ("stage1.reward.k_e", 3.0, stage1),  # the stage-1 reward: every TD3_1 (TD3_2 through TD3_1's weights)
        ("stage1.td3.actor_hidden", [32, 32], stage1),  # TD3_1's network
        ("stage2.td3.actor_hidden", [32, 32], every - stage1),  # the formation learners' network
        ("stage2.k_d2", 40.0, every - stage1),  # the formation reward
        ("baselines.kanayama.k_x", 3.0, residual),  # the residual's base law, nothing else
        ("stage1.action_range", 30.0, every),  # every follower's action range
    ]:
        assert moved(before, fingerprints(with_overrides(cfg, {key: value}), run)) == want, key
    _write_gp(run.gp_models, 2.0)  # a refit (another GP hyperparameter, other data): new GP tensors
    assert moved(before, fingerprints(cfg, run)) == every - nominal  # all but the nominal-model ablation
