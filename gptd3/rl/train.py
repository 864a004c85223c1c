"""Training jobs for stable-baselines3 TD3/DDPG with checkpoints, resume and model selection.

A :class:`TrainJob` is a picklable recipe (an environment factory, hyperparameters and the resolved
settings it was built from); :func:`train_job` runs one. :func:`gptd3.rl.runner.run_jobs` runs many in
parallel worker processes behind one progress bar.

Checkpoints. Every ``checkpoint_every`` learning steps (a multiple of the episode length, so a
checkpoint falls on an episode boundary) a job saves, atomically, under ``checkpoints/<name>-<fp>/``:
the SB3 model, its replay buffer, the random-number states (Python, NumPy, torch and the
environment's) and the learning curve so far. ``<fp>`` is a fingerprint of everything that determines
the result: the config sections its environment factory and validation score are given (their
training values: fields that only select or evaluate jobs are left out), its TD3 settings, budget and
seed, the contents of the model files it builds on, and the code of every package module the training
imports (:func:`gptd3.core.codebase.source_digest`: syntax trees, so docstrings, comments and moves
change nothing). A
rerun after an interruption resumes from the last checkpoint instead of starting over, and a job whose
fingerprint already has a finished checkpoint is not trained again. Because the random states are
restored at an episode boundary, a resumed run reproduces the uninterrupted one (a test checks this).

Model selection. A job may carry a ``validate`` function (e.g. the mean return of a few fixed episodes
from training-distribution starts, never the test starts). It runs at every checkpoint boundary and at
the end; the model with the best score is the one exported, as SB3's ``EvalCallback`` does with its
best model. The scores and the selected step are saved with the learning curve.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import pickle
import random
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.noise import NormalActionNoise
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv

from gptd3.core.codebase import source_digest
from gptd3.core.config import TD3Config, training_values
from gptd3.core.io import atomic_path, write_json
from gptd3.rl import policies  # noqa: F401  (saved TD3_1 models name DualPathTD3Policy: loading imports it)
from gptd3.rl.saved import LEARNERS

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class TrainJob:
    """One training run.

    Attributes:
        name: Unique name, e.g. ``td3_1_s0``; the model is saved as ``out_dir/<name>.zip``.
        algo: ``td3`` or ``ddpg``.
        seed: Seed of SB3, NumPy, torch and the environment.
        total_steps: Learning steps (vectorised env steps).
        checkpoint_every: Steps between checkpoints.
        env_factory: Picklable zero-argument callable returning a Gymnasium env or an SB3 ``VecEnv``.
        policy: SB3 policy (class or name).
        hp: Hyperparameters.
        out_dir: Where the final model and its learning curve go.
        ckpt_dir: Root of the checkpoints.
        settings: What else decides the result, as plain data: the content digests of the model files it
            builds on, and labels of the variant. All of it enters the fingerprint.
        policy_kwargs: Extra SB3 policy keyword arguments (merged with the net sizes from ``hp``).
        validate: Optional model-selection score (see the module docstring).
        backend: ``rl.backend``: ``batched`` (:mod:`gptd3.rl.batched`) or ``sb3`` (:data:`LEARNERS`).
        batch_seeds: ``rl.batch_seeds``, the most seeds the batched learner trains in one process. Not part
            of the fingerprint: a seed's result does not depend on its batch.
        device: ``rl.device``, where the networks train (part of the fingerprint: a GPU's results differ).
    """

    name: str
    algo: str
    seed: int
    total_steps: int
    checkpoint_every: int
    env_factory: Callable[[], Any]
    policy: Any
    hp: TD3Config
    out_dir: Path
    ckpt_dir: Path
    settings: dict = field(default_factory=dict)
    policy_kwargs: dict = field(default_factory=dict)
    validate: Callable[[BaseAlgorithm], float] | None = None
    backend: str = "batched"
    batch_seeds: int = 10
    device: str = "cpu"

    @functools.cached_property
    def fingerprint(self) -> str:
        """Hash of the job's recipe, its resolved ``settings`` and the source of the code training runs.

        Computed once per job (and carried to the worker with it), so editing the source while a job runs
        cannot move its checkpoints.
        """
        h = hashlib.sha256()
        h.update(self.description().encode())
        h.update(source_digest(self.code_modules).encode())
        return h.hexdigest()[:12]

    def description(self) -> str:
        """The job's recipe as JSON (what :attr:`fingerprint` hashes beside the code)."""
        desc = {
            "name": self.name,
            "algo": self.algo,
            "backend": self.backend,
            "device": self.device,
            "seed": self.seed,
            "total_steps": self.total_steps,
            "checkpoint_every": self.checkpoint_every,
            "policy": self.policy if isinstance(self.policy, str) else _qualname(self.policy),
            "hp": self.hp.model_dump(mode="json"),
            "policy_kwargs": repr(sorted(self.policy_kwargs.items())),
            "env": _describe(self.env_factory),
            "validate": _describe(self.validate) if self.validate is not None else None,
            "settings": self.settings,
        }
        return json.dumps(desc, sort_keys=True, default=str)

    @property
    def code_modules(self) -> list[str]:
        """The package modules whose code decides what this job produces (their imports follow)."""
        mods = {__name__, _module_of(self.env_factory)}
        if self.backend == "batched":
            mods.add("gptd3.rl.batch_runs")  # and the learner it imports
        if not isinstance(self.policy, str):
            mods.add(self.policy.__module__)
        if self.validate is not None:
            mods.add(_module_of(self.validate))
        return sorted(m for m in mods if m.startswith("gptd3"))

    @property
    def learner(self) -> type[BaseAlgorithm]:
        """The algorithm class that trains this job."""
        if self.backend not in LEARNERS:
            raise ValueError(f"rl.backend: expected one of {', '.join(LEARNERS)}, got {self.backend!r}")
        return LEARNERS[self.backend][self.algo]

    @property
    def model_path(self) -> Path:
        return self.out_dir / f"{self.name}.zip"

    @property
    def curve_path(self) -> Path:
        return self.out_dir / f"{self.name}.curve.json"

    @property
    def checkpoint_path(self) -> Path:
        return self.ckpt_dir / f"{self.name}-{self.fingerprint}"


def _qualname(obj: Any) -> str:
    """The object's name within its module: a fingerprint names the code it runs, not the folder it sits in
    (the code itself enters through :func:`~gptd3.core.codebase.source_digest`), so a move changes none."""
    return obj.__qualname__


def _module_of(factory: Callable) -> str:
    return getattr(factory, "func", factory).__module__


def _describe(factory: Callable) -> str:
    """The factory's function and its arguments as plain data: the configuration sections it is given (the
    values it reads, :func:`_plain`), paths and names."""
    func = getattr(factory, "func", factory)
    args = [_plain(a) for a in getattr(factory, "args", ())]
    kwargs = {k: _plain(v) for k, v in getattr(factory, "keywords", {}).items()}
    return json.dumps([_qualname(func), args, kwargs], sort_keys=True, default=str)


def _plain(value: Any) -> Any:
    """A factory argument as plain data: a dataclass of sections (a task) field by field with its class
    name, anything else as :func:`gptd3.core.config.training_values` gives it (a section without its
    evaluation-only fields, which decide nothing a job produces)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return {"__class__": type(value).__qualname__, **fields}
    return training_values(value)


# --------------------------------------------------------------------------------------------------
# Random states, checkpoints
# --------------------------------------------------------------------------------------------------


def _env_rng_states(venv: VecEnv) -> list:
    return [g.bit_generator.state for g in venv.env_method("rng_at_last_reset")]


def _set_env_rng_states(venv: VecEnv, states: list) -> None:
    for i, s in enumerate(states):
        gen = np.random.Generator(np.random.PCG64())
        gen.bit_generator.state = s
        venv.env_method("set_rng", gen, indices=[i])


def _rng_snapshot(model: BaseAlgorithm) -> dict:
    return {
        "python": random.getstate(),
        "numpy": np.random.get_state(),  # noqa: NPY002
        "torch": torch.get_rng_state(),
        "env": _env_rng_states(model.get_env()),
        "action_space": model.action_space.np_random.bit_generator.state,
    }


def _restore_rng(snap: dict, model: BaseAlgorithm) -> None:
    """Put every random state back after ``load`` (which reseeds everything from the model's seed)."""
    random.setstate(snap["python"])
    np.random.set_state(snap["numpy"])  # noqa: NPY002 (SB3 draws action noise from the legacy global state)
    torch.set_rng_state(snap["torch"])
    venv = model.get_env()
    _set_env_rng_states(venv, snap["env"])
    # load() also queued the seed for the next env.reset(), which would overwrite the restored states
    venv._reset_seeds()
    model.action_space.np_random.bit_generator.state = snap["action_space"]


class _JobCallback(BaseCallback):
    """Learning curve (sum of the sub-environments' returns per episode), checkpoints, progress."""

    def __init__(self, job: TrainJob, curve: list, selection: dict, progress: Any, report_every: int = 500) -> None:
        super().__init__()
        self.job = job
        self.curve = curve
        self.selection = selection
        self.progress = progress
        self.report_every = report_every
        self._ret = None
        self._reported = 0
        self._episode_end = -1

    def _on_rollout_start(self) -> None:
        # Called after the previous step's gradient updates and before the next environment step: the one
        # point where model, buffer and random states are exactly what a resumed run starts from.
        n = self.num_timesteps
        if n == self._episode_end and n % self.job.checkpoint_every == 0 and 0 < n < self.job.total_steps:
            validate(self.job, self.model, self.selection)
            save_checkpoint(self.job, self.model, self.curve, self.selection)

    def _on_step(self) -> bool:
        rewards = np.asarray(self.locals["rewards"], dtype=float)
        dones = np.asarray(self.locals["dones"], dtype=bool)
        self._ret = rewards.copy() if self._ret is None else self._ret + rewards
        if dones.all():
            self.curve.append([int(self.num_timesteps), float(self._ret.sum())])
            self._ret = None
            self._episode_end = self.num_timesteps
        if self.progress is not None and self.num_timesteps - self._reported >= self.report_every:
            self.progress.put((self.job.name, self.num_timesteps - self._reported))
            self._reported = self.num_timesteps
        return True

    def _on_training_end(self) -> None:
        if self.progress is not None and self.num_timesteps > self._reported:
            self.progress.put((self.job.name, self.num_timesteps - self._reported))
            self._reported = self.num_timesteps


def validate(job: TrainJob, model: BaseAlgorithm, selection: dict) -> None:
    """Score the current policy (if the job validates) and keep it in the checkpoint if it is the best."""
    if job.validate is None:
        return
    score = float(job.validate(model))
    n = int(model.num_timesteps)
    selection.setdefault("scores", []).append([n, score])
    if selection.get("best_score") is None or score > selection["best_score"]:
        selection.update(best_score=score, best_step=n)
        job.checkpoint_path.mkdir(parents=True, exist_ok=True)
        with atomic_path(job.checkpoint_path / "best_model.zip") as tmp:
            model.save(tmp)


def save_checkpoint(
    job: TrainJob, model: BaseAlgorithm, curve: list, selection: dict | None = None, final: bool = False
) -> Path:
    """Write model, replay buffer, random states, curve and selection state into the checkpoint directory."""
    d = job.checkpoint_path
    d.mkdir(parents=True, exist_ok=True)
    with atomic_path(d / "model.zip") as tmp:
        model.save(tmp)
    with atomic_path(d / "replay_buffer.pkl") as tmp:
        model.save_replay_buffer(tmp)
    with atomic_path(d / "rng.pkl") as tmp:
        tmp.write_bytes(pickle.dumps(_rng_snapshot(model)))
    # the state file is written last: a checkpoint exists only once everything above is in place
    state = {"num_timesteps": int(model.num_timesteps), "final": final, "curve": curve, "selection": selection or {}}
    write_json(d / "state.json", state)
    return d


def _load_state(job: TrainJob) -> dict | None:
    p = job.checkpoint_path / "state.json"
    return json.loads(p.read_text()) if p.is_file() else None


# --------------------------------------------------------------------------------------------------
# One job
# --------------------------------------------------------------------------------------------------


def _as_vec(env: Any) -> VecEnv:
    return env if isinstance(env, VecEnv) else DummyVecEnv([lambda: env])


def build_model(job: TrainJob, venv: VecEnv) -> BaseAlgorithm:
    """A fresh SB3 model for ``job`` on ``venv``."""
    hp = job.hp
    n_act = venv.action_space.shape[0]
    kwargs = dict(
        learning_rate=hp.learning_rate,
        buffer_size=hp.buffer_size,
        batch_size=hp.batch_size,
        gamma=hp.gamma,
        tau=hp.tau,
        learning_starts=hp.learning_starts,
        train_freq=hp.train_freq,
        gradient_steps=hp.gradient_steps,
        action_noise=NormalActionNoise(np.zeros(n_act), hp.action_noise_std * np.ones(n_act)),
        policy_kwargs={
            "net_arch": {"pi": list(hp.actor_hidden), "qf": list(hp.critic_hidden)},
            "optimizer_kwargs": {"foreach": True},
            **job.policy_kwargs,
        },
        seed=job.seed,
        device=job.device,
        verbose=0,
    )
    if job.algo == "td3":
        kwargs.update(
            policy_delay=hp.policy_delay, target_policy_noise=hp.target_noise, target_noise_clip=hp.target_noise_clip
        )
    return job.learner(job.policy, venv, **kwargs)


def train_job(job: TrainJob, progress: Any = None, stop_after: int | None = None) -> dict:
    """Train (or resume, or reuse) one job; returns its summary.

    Args:
        job: The recipe.
        progress: Optional queue receiving ``(name, steps)`` increments.
        stop_after: Stop (as if interrupted) once this many steps are done; for tests of resuming.
    """
    if job.backend != "sb3":
        raise ValueError(
            f"train_job trains rl.backend sb3 jobs; {job.name} is {job.backend!r} (gptd3.rl.runner.train_one)"
        )
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    state = _load_state(job)
    if state and state.get("final"):
        return _reuse_finished(job, state, progress)
    venv = _as_vec(job.env_factory())
    if state:
        model, curve, selection, resumed_from = _resume(job, state, venv, progress)
    else:
        model, curve, selection, resumed_from = build_model(job, venv), [], {}, 0
    target = job.total_steps if stop_after is None else min(job.total_steps, stop_after)
    remaining = target - model.num_timesteps
    if remaining > 0:
        model.learn(remaining, callback=_JobCallback(job, curve, selection, progress), reset_num_timesteps=False)
    if model.num_timesteps < job.total_steps:
        if model.num_timesteps % job.checkpoint_every == 0:  # the boundary an uninterrupted run validates at
            validate(job, model, selection)
        save_checkpoint(job, model, curve, selection)
        return {"name": job.name, "interrupted_at": int(model.num_timesteps)}
    validate(job, model, selection)
    save_checkpoint(job, model, curve, selection, final=True)
    _export(job, curve, selection)
    wall = time.perf_counter() - t0
    done = job.total_steps - resumed_from
    return {
        "name": job.name,
        "seed": job.seed,
        "resumed_from": int(resumed_from),
        "reused": False,
        "wall_seconds": round(wall, 2),
        "steps_per_s": round(done / wall, 1) if wall > 0 else None,
    }


def _reuse_finished(job: TrainJob, state: dict, progress: Any) -> dict:
    """The summary of a job whose final checkpoint exists: its exports rewritten, nothing trained."""
    log.info("%s: finished checkpoint %s reused", job.name, job.checkpoint_path.name)
    _export(job, state["curve"], state.get("selection", {}))
    if progress is not None:
        progress.put((job.name, job.total_steps))
    return {
        "name": job.name,
        "seed": job.seed,
        "resumed_from": job.total_steps,
        "reused": True,
        "wall_seconds": 0.0,
        "steps_per_s": None,
    }


def _resume(job: TrainJob, state: dict, venv: Any, progress: Any) -> tuple[Any, list, dict, int]:
    """The model of an interrupted job's checkpoint with its replay buffer and random states restored, and
    its learning curve, selection record and step count."""
    model = job.learner.load(job.checkpoint_path / "model.zip", env=venv, device=job.device)
    model.load_replay_buffer(job.checkpoint_path / "replay_buffer.pkl")
    _restore_rng(pickle.loads((job.checkpoint_path / "rng.pkl").read_bytes()), model)
    curve = state["curve"]
    selection = state.get("selection", {})
    resumed_from = model.num_timesteps
    log.info("%s: resuming from step %d", job.name, resumed_from)
    if progress is not None:
        progress.put((job.name, resumed_from))
    return model, curve, selection, resumed_from


def _export(job: TrainJob, curve: list, selection: dict) -> None:
    """Copy the finished (or, with validation, the best) model into ``out_dir``, atomically."""
    job.out_dir.mkdir(parents=True, exist_ok=True)
    src = job.checkpoint_path / ("best_model.zip" if job.validate is not None else "model.zip")
    with atomic_path(job.model_path) as tmp:
        shutil.copyfile(src, tmp)
    write_json(
        job.curve_path,
        {
            "name": job.name,
            "seed": job.seed,
            "fingerprint": job.fingerprint,
            "steps": [c[0] for c in curve],
            "episode_return": [c[1] for c in curve],
            "validation": selection,
        },
    )
