"""Training runs of the seed-batched learner (:mod:`gptd3.rl.batched`): a batch of jobs trained, checkpointed,
resumed and exported.

:func:`train_batch` trains the jobs of one recipe that differ only in their seed as one
:class:`~gptd3.rl.batched.SeedBatch`. Checkpoints hold the whole batch (weights, Adam moments, replay buffers,
random states, curves, selection) at an episode boundary, in a folder named after the members' fingerprints
(:func:`batch_dir`); a resumed run reproduces the uninterrupted one. A finished seed leaves the final checkpoint
of its own job (:attr:`gptd3.rl.train.TrainJob.checkpoint_path`), so a rerun reuses it in any batch.
"""

from __future__ import annotations

import hashlib
import logging
import pickle
import time
from collections.abc import Sequence
from typing import Any

import torch

from gptd3.core.io import atomic_path, write_json
from gptd3.rl.batched import SeedBatch
from gptd3.rl.train import TrainJob, _export, _load_state, _reuse_finished, validate

log = logging.getLogger(__name__)
REPORT_EVERY = 500
"""Learning steps between a seed's progress reports."""


def batch_dir(jobs: Sequence[TrainJob]):
    """The checkpoint folder of a batch: named after its members' fingerprints."""
    h = hashlib.sha256(" ".join(j.fingerprint for j in jobs).encode()).hexdigest()[:12]
    return jobs[0].ckpt_dir / f"batch-{jobs[0].name}-{len(jobs)}-{h}"


def _save(batch: SeedBatch, jobs: Sequence[TrainJob]) -> None:
    d = batch_dir(jobs)
    d.mkdir(parents=True, exist_ok=True)
    with atomic_path(d / "batch.pkl") as tmp:
        tmp.write_bytes(pickle.dumps(batch.state(), protocol=pickle.HIGHEST_PROTOCOL))
    write_json(d / "state.json", {"num_timesteps": batch.num_timesteps})  # last: the checkpoint is whole


def train_batch(jobs: Sequence[TrainJob], progress: Any = None, stop_after: int | None = None) -> list[dict]:
    """Train (or resume, or reuse) jobs of one recipe as one seed batch; their summaries in job order.

    A job whose final checkpoint exists is reused as :func:`gptd3.rl.train.train_job` reuses it; the others
    train together. ``stop_after`` stops (as if interrupted) once that many steps are done (tests).
    """
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    summaries: dict[str, dict] = {}
    todo = []
    for j in jobs:
        st = _load_state(j)
        if st and st.get("final"):
            summaries[j.name] = _reuse_finished(j, st, progress)
        else:
            todo.append(j)
    if todo:
        for s in _train(todo, progress, stop_after, t0):
            summaries[s["name"]] = s
    return [summaries[j.name] for j in jobs]


def _train(jobs: list[TrainJob], progress: Any, stop_after: int | None, t0: float) -> list[dict]:
    batch = SeedBatch(jobs)
    total = jobs[0].total_steps
    every = jobs[0].checkpoint_every
    d = batch_dir(jobs)
    resumed_from = 0
    if (d / "state.json").is_file():
        batch.restore(pickle.loads((d / "batch.pkl").read_bytes()))
        resumed_from = batch.num_timesteps
        log.info("%s: resuming %d seeds from step %d", jobs[0].name, len(jobs), resumed_from)
        batch.start(seeded=False)
    else:
        batch.start(seeded=True)
    _report(progress, jobs, resumed_from)
    reported = resumed_from
    target = total if stop_after is None else min(total, stop_after)
    while batch.num_timesteps < target:
        ended = batch.learn_step()
        n = batch.num_timesteps
        if n - reported >= REPORT_EVERY:
            _report(progress, jobs, n - reported)
            reported = n
        if ended.all() and n % every == 0 and 0 < n < target:  # at target, the lines below validate and save
            _validate_all(batch)
            _save(batch, jobs)
    _report(progress, jobs, batch.num_timesteps - reported)
    if batch.num_timesteps < total:
        if batch.num_timesteps % every == 0:
            _validate_all(batch)
        _save(batch, jobs)
        return [{"name": j.name, "interrupted_at": int(batch.num_timesteps)} for j in jobs]
    _validate_all(batch)
    wall = time.perf_counter() - t0
    out = []
    for s, j in enumerate(jobs):
        _finish(j, batch.model(s, moments=True), batch.curves[s], batch.selections[s])
        out.append(
            {
                "name": j.name,
                "seed": j.seed,
                "resumed_from": int(resumed_from),
                "reused": False,
                "batch": len(jobs),
                "wall_seconds": round(wall, 2),
                "steps_per_s": round((total - resumed_from) * len(jobs) / wall, 1) if wall > 0 else None,
            }
        )
    return out


def _validate_all(batch: SeedBatch) -> None:
    for s, j in enumerate(batch.jobs):
        validate(j, batch.model(s), batch.selections[s])


def _finish(job: TrainJob, model, curve: list, selection: dict) -> None:
    """Seed ``job``'s final checkpoint (the model and, last, the state file that marks it final) and exports."""
    d = job.checkpoint_path
    d.mkdir(parents=True, exist_ok=True)
    with atomic_path(d / "model.zip") as tmp:
        model.save(tmp)
    state = {"num_timesteps": int(model.num_timesteps), "final": True, "curve": curve, "selection": selection}
    write_json(d / "state.json", state)
    _export(job, curve, selection)


def _report(progress: Any, jobs: Sequence[TrainJob], steps: int) -> None:
    if progress is not None and steps > 0:
        for j in jobs:
            progress.put((j.name, steps))
