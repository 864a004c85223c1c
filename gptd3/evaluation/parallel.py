"""Evaluation work spread over processes: independent tasks, results in task order, one progress bar."""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor

import torch

from gptd3.numerics import resolve_workers
from gptd3.progress import Progress


def pmap(fn: Callable, tasks: Sequence[tuple], workers: int | str, desc: str = "evaluating") -> list:
    """``[fn(*task) for task in tasks]`` on ``workers`` spawned processes (``"auto"`` or a number, capped by
    the cores this process may use and the tasks), with a progress bar. ``fn`` and the tasks must be
    picklable."""
    workers = resolve_workers(workers, len(tasks))
    with Progress(len(tasks), desc, unit="task") as bar:
        if workers == 1:
            out = []
            for t in tasks:
                out.append(fn(*t))
                bar.update(1)
            return out
        with ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn")) as pool:
            out = []
            for res in pool.map(fn, *zip(*tasks, strict=True), chunksize=max(1, len(tasks) // (8 * workers))):
                out.append(res)
                bar.update(1)
            return out


_CACHE: dict = {}


def one_thread() -> None:
    """Limit torch to one thread in this worker (the workers already use every core between them)."""
    torch.set_num_threads(1)


def worker_cached(key, build: Callable[[], object]):
    """``build()`` once per worker process and key (e.g. the GP predictor and the loaded controllers that
    every task of a sweep shares)."""
    if key not in _CACHE:
        one_thread()
        _CACHE[key] = build()
    return _CACHE[key]
