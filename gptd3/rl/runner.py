"""Run many training jobs behind one progress bar, on this machine's cores or on a Ray cluster.

Kept apart from :mod:`gptd3.rl.train` so that how jobs are scheduled and displayed is not part of what
they produce (the training code's import closure is in every checkpoint fingerprint). Either runner calls
the same :func:`~gptd3.rl.train.train_job` on the same jobs, so the results are the same.

Runners (:func:`resolve_runner` picks one):

* ``local`` (the default): parallel worker processes (``spawn``, one per core) on this machine.
* ``ray``: one Ray task per job (``num_cpus=1``), on the cluster at ``RAY_ADDRESS`` or on a Ray instance
  started here for the call. A task trains into a temporary folder on its node and sends the exported
  files back; the driver writes them into ``job.out_dir`` (atomically), so results need no shared
  filesystem. A task whose worker dies (a lost node, a killed process) is retried up to
  :data:`MAX_RETRIES` times, and the retry resumes from the job's last checkpoint when ``job.ckpt_dir``
  is on a filesystem its node sees (always so on one machine). See ``docs/sweeps.md``.
"""

from __future__ import annotations

import dataclasses
import logging
import multiprocessing as mp
import os
import queue
import tempfile
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from gptd3.core.io import atomic_path
from gptd3.core.numerics import resolve_workers
from gptd3.core.progress import Progress
from gptd3.rl.batch_runs import train_batch
from gptd3.rl.batched import batches
from gptd3.rl.train import TrainJob, train_job

RUNNERS = ("local", "ray")
RUNNER_ENV = "GPTD3_RUNNER"
"""Environment variable choosing the runner when ``run_jobs`` is not told (``local`` or ``ray``)."""
MAX_RETRIES = 3
"""How often Ray reruns a job whose worker process or node was lost (not a job that raised)."""


def resolve_runner(runner: str | None = None, configured: str = "local") -> str:
    """The runner to use: ``runner`` if given, else ``$GPTD3_RUNNER``, else ``ray`` when ``$RAY_ADDRESS``
    names a cluster, else ``configured`` (``runner`` in params.yaml)."""
    choice = runner or os.environ.get(RUNNER_ENV) or ("ray" if os.environ.get("RAY_ADDRESS") else configured)
    if choice not in RUNNERS:
        raise ValueError(f"runner: {choice!r}: unknown runner (expected one of: {', '.join(RUNNERS)})")
    return choice


def run_jobs(
    jobs: Sequence[TrainJob],
    workers: int | str,
    desc: str = "training",
    runner: str | None = None,
    configured: str = "local",
) -> list[dict]:
    """Run jobs with one progress bar that shows steps, jobs done and the time left. Returns the jobs'
    summaries in job order.

    Args:
        jobs: The jobs; their names must be unique.
        workers: Parallel jobs on this machine, ``"auto"`` (every core this process may use) or a number
            (capped by those cores): the ``local`` runner's processes, or the CPUs of a Ray instance started
            here. On a Ray cluster the cluster's CPUs decide.
        desc: The progress bar's label.
        runner: ``local`` or ``ray``; None: see :func:`resolve_runner`.
        configured: The runner params.yaml names (``runner``), used when nothing overrides it.

    A failed job raises in the caller after the others finish; finished models stay valid.
    """
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ValueError(f"job names must be unique, got {names}")
    runner = resolve_runner(runner, configured)
    workers = resolve_workers(workers, len(jobs))
    for j in jobs:
        _ = j.fingerprint  # fix it now, before the job is pickled to a worker
    with Progress(sum(j.total_steps for j in jobs), desc) as bar:
        bar.note(f"0/{len(jobs)} jobs done")
        if runner == "ray":
            return _run_ray(jobs, workers, bar)
        return _run_local(jobs, workers, bar)


# --------------------------------------------------------------------------------------------------
# local: worker processes on this machine
# --------------------------------------------------------------------------------------------------


def units(jobs: Sequence[TrainJob], workers: int) -> list[list[TrainJob]]:
    """What one worker trains at a time: a seed batch of the batched learner's jobs (:func:`gptd3.rl.batched.batches`,
    at most ``rl.batch_seeds`` seeds of one recipe), one job of SB3's."""
    batched = [j for j in jobs if j.backend == "batched"]
    out = batches(batched, min(j.batch_seeds for j in batched), workers) if batched else []
    return out + [[j] for j in jobs if j.backend != "batched"]


def train_one(job: TrainJob, progress=None, stop_after: int | None = None) -> dict:
    """Train one job on its backend (the batched learner as a batch of one seed); ``stop_after`` as in
    :func:`~gptd3.rl.train.train_job`."""
    if job.backend == "batched":
        return train_batch([job], progress, stop_after)[0]
    return train_job(job, progress, stop_after)


def train_unit(unit: list[TrainJob], progress=None) -> list[dict]:
    """Train one :func:`units` entry; its jobs' summaries."""
    return train_batch(unit, progress) if unit[0].backend == "batched" else [train_job(unit[0], progress)]


def _run_local(jobs: Sequence[TrainJob], workers: int, bar: Progress) -> list[dict]:
    todo = units(jobs, workers)
    summaries: dict[str, dict] = {}
    if workers == 1:
        for u in todo:
            summaries.update((s["name"], s) for s in train_unit(u, _LocalQueue(bar)))
            bar.note(f"{len(summaries)}/{len(jobs)} jobs done")
        return [summaries[j.name] for j in jobs]
    ctx = mp.get_context("spawn")
    with ctx.Manager() as manager:
        q = manager.Queue()
        with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
            futures = {pool.submit(train_unit, u, q): u for u in todo}
            done = 0
            while done < len(jobs):
                _drain(q, bar, timeout=1.0)
                now = sum(len(u) for f, u in futures.items() if f.done())
                if now != done:
                    done = now
                    bar.note(f"{done}/{len(jobs)} jobs done")
            _drain(q, bar, timeout=0.0)
            for f in futures:
                summaries.update((s["name"], s) for s in f.result())
            return [summaries[j.name] for j in jobs]


class _LocalQueue:
    """The progress queue of a job run in this process: increments go straight to the bar."""

    def __init__(self, bar: Progress) -> None:
        self.bar = bar

    def put(self, item: tuple[str, int]) -> None:
        self.bar.update(item[1])


def _drain(q, bar: Progress, timeout: float) -> None:
    try:
        item = q.get(timeout=timeout) if timeout > 0 else q.get_nowait()
        bar.update(item[1])
        while True:
            bar.update(q.get_nowait()[1])
    except queue.Empty:
        pass


# --------------------------------------------------------------------------------------------------
# ray: one task per job, outputs sent back to the driver
# --------------------------------------------------------------------------------------------------


def _run_ray(jobs: Sequence[TrainJob], workers: int, bar: Progress) -> list[dict]:
    """Submit every job as a Ray task, show their progress, write each finished job's files as it comes."""
    # lazy: Ray is optional and heavy; only the ray runner imports it
    import ray
    from ray.util.queue import Queue  # lazy: as ray above

    started_here = _connect_ray(workers)
    progress, pending = None, {}
    try:
        # The tasks put (job name, steps) increments into this queue (an actor); the driver polls it.
        progress = Queue(actor_options={"num_cpus": 0})
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES)(_train_on_worker)
        pending = {task.remote(unit, progress, os.getcwd()): unit for unit in units(jobs, workers)}
        counter = _StepCounter(jobs, bar)
        summaries: dict[str, dict] = {}
        errors: list[BaseException] = []
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=1.0)
            counter.drain(progress)
            for ref in ready:
                unit = pending.pop(ref)
                try:
                    results = ray.get(ref)
                except Exception as exc:  # the others go on; raised below, as the local runner does
                    errors.append(exc)
                    continue
                for job, (summary, files) in zip(unit, results, strict=True):
                    _write_outputs(job, files)
                    summaries[job.name] = summary
                bar.note(f"{len(summaries)}/{len(jobs)} jobs done")
        counter.drain(progress)
        if errors:
            raise errors[0]
        return [summaries[j.name] for j in jobs]
    finally:  # normally nothing is pending here; after Ctrl-C the tasks stop (their checkpoints stay)
        for ref in pending:
            ray.cancel(ref)
        if progress is not None:
            progress.shutdown(force=True)
        if started_here:
            ray.shutdown()


def _connect_ray(workers: int) -> bool:
    """Connect to the cluster at ``$RAY_ADDRESS``, or start a Ray instance with ``workers`` CPUs here,
    unless this process is connected already. True if this call did it (the caller shuts it down)."""
    import ray  # lazy: Ray is optional and heavy; only the ray runner imports it

    if ray.is_initialized():
        return False
    address = os.environ.get("RAY_ADDRESS")
    if address:
        ray.init(address=address, logging_level=logging.WARNING)
    else:
        ray.init(num_cpus=workers, include_dashboard=False, logging_level=logging.WARNING)
    return True


def _train_on_worker(unit: list[TrainJob], progress, cwd: str) -> list[tuple[dict, dict[str, bytes]]]:
    """The Ray task: train one :func:`units` entry exporting into a temporary folder; return each job's summary
    and exported files (``<name>.zip`` and ``<name>.curve.json``) as ``{file name: bytes}``.

    Runs in the driver's working directory ``cwd`` where the node has it (a checkout every node mounts at
    the same path), so the jobs' relative paths (the GP models, ``job.ckpt_dir``) mean what they mean to
    the driver. Checkpoints go to ``job.ckpt_dir`` as with the local runner, so a retried task resumes.
    """
    if os.path.isdir(cwd):
        os.chdir(cwd)
    with tempfile.TemporaryDirectory(prefix=f"gptd3-{unit[0].name}-") as tmp:
        summaries = train_unit([_exporting_to(j, Path(tmp)) for j in unit], progress)
        out = []
        for job, summary in zip(unit, summaries, strict=True):
            mine = (job.model_path.name, job.curve_path.name)
            out.append((summary, {n: (Path(tmp) / n).read_bytes() for n in mine if (Path(tmp) / n).is_file()}))
    return out


def _exporting_to(job: TrainJob, out_dir: Path) -> TrainJob:
    """``job`` with another ``out_dir`` (not part of the fingerprint) and the fingerprint the driver fixed."""
    moved = dataclasses.replace(job, out_dir=out_dir)
    moved.__dict__["fingerprint"] = job.fingerprint  # the cached_property's slot: not recomputed on the worker
    return moved


def _write_outputs(job: TrainJob, files: dict[str, bytes]) -> None:
    """Write a finished job's exported files into ``job.out_dir``, each atomically, the model first."""
    for name in sorted(files, key=lambda n: n != job.model_path.name):
        with atomic_path(job.out_dir / name) as tmp:
            tmp.write_bytes(files[name])


class _StepCounter:
    """Moves the tasks' step increments from the Ray queue to the bar.

    A retried job reports again from its checkpoint, so each job's count is capped at its total steps.
    """

    def __init__(self, jobs: Sequence[TrainJob], bar: Progress) -> None:
        self.bar = bar
        self.left = {j.name: j.total_steps for j in jobs}

    def drain(self, progress) -> None:
        n = progress.qsize()
        if n:
            for name, steps in progress.get_nowait_batch(n):
                steps = min(steps, self.left[name])
                self.left[name] -= steps
                self.bar.update(steps)
