"""Run many training jobs: parallel worker processes (one per core) behind one progress bar.

Kept apart from :mod:`gptd3.rl.train` so that how jobs are scheduled and displayed is not part of what
they produce (the training code's import closure is in every checkpoint fingerprint).
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

from gptd3.progress import Progress
from gptd3.rl.train import TrainJob, train_job


def run_jobs(jobs: Sequence[TrainJob], workers: int, desc: str = "training") -> list[dict]:
    """Run jobs on ``workers`` processes (capped by the cores available) with one progress bar that
    shows steps, jobs done and the time left. Returns the jobs' summaries in job order.

    A failed job raises in the caller after the others finish; finished models stay valid.
    """
    names = [j.name for j in jobs]
    if len(set(names)) != len(names):
        raise ValueError(f"job names must be unique, got {names}")
    workers = max(1, min(workers, len(jobs), os.cpu_count() or 1))
    for j in jobs:
        _ = j.fingerprint  # fix it now, before the job is pickled to a worker
    with Progress(sum(j.total_steps for j in jobs), desc) as bar:
        bar.note(f"0/{len(jobs)} jobs done")
        if workers == 1:
            out = []
            for j in jobs:
                out.append(train_job(j, _LocalQueue(bar)))
                bar.note(f"{len(out)}/{len(jobs)} jobs done")
            return out
        ctx = mp.get_context("spawn")
        with ctx.Manager() as manager:
            q = manager.Queue()
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futures = [pool.submit(train_job, j, q) for j in jobs]
                done = 0
                while done < len(futures):
                    _drain(q, bar, timeout=1.0)
                    now = sum(f.done() for f in futures)
                    if now != done:
                        done = now
                        bar.note(f"{done}/{len(jobs)} jobs done")
                _drain(q, bar, timeout=0.0)
                return [f.result() for f in futures]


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
