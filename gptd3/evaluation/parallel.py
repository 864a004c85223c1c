"""Evaluation work spread over processes: independent tasks, results in task order, one progress bar."""

from __future__ import annotations

import hashlib
import multiprocessing as mp
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path

import torch
from pydantic import BaseModel

from gptd3.core.numerics import resolve_workers
from gptd3.core.progress import Progress

_SHARED: dict[int, ProcessPoolExecutor] | None = None
"""The worker pools of the :func:`shared_pools` block in force, by size; ``None`` outside one."""


def _spawn(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))


@contextmanager
def shared_pools() -> Iterator[None]:
    """Within this block, every :func:`pmap` on more than one worker reuses one pool of worker processes per
    size, started by the first such call and shut down when the block ends, instead of starting its own.
    A stage with several sweeps then starts its processes, imports torch in them and builds what
    :func:`worker_cached` keeps (the GP predictor, the loaded controllers) once, not once per sweep. Each
    task's result is the same either way; the caches live as long as the block, so a block must hold one
    stage's work only (one configuration, models that no longer change). Blocks do not nest; as a decorator
    (``@shared_pools()``) it makes one block of each call."""
    global _SHARED
    if _SHARED is not None:
        raise RuntimeError("shared_pools: already inside a shared_pools block")
    _SHARED = {}
    try:
        yield
    finally:
        pools, _SHARED = _SHARED, None
        for pool in pools.values():
            pool.shutdown()


def pmap(fn: Callable, tasks: Sequence[tuple], workers: int | str, desc: str = "evaluating") -> list:
    """``[fn(*task) for task in tasks]`` on ``workers`` spawned processes (``"auto"`` or a number, capped by
    the cores this process may use and the tasks), with a progress bar. ``fn`` and the tasks must be
    picklable. Inside :func:`shared_pools` the processes are those of the block's pool of that size."""
    workers = resolve_workers(workers, len(tasks))
    with Progress(len(tasks), desc, unit="task") as bar:
        if workers == 1:
            out = []
            for t in tasks:
                out.append(fn(*t))
                bar.update(1)
            return out
        if _SHARED is None:
            with _spawn(workers) as pool:
                return _map(pool, fn, tasks, workers, bar)
        if workers not in _SHARED:
            _SHARED[workers] = _spawn(workers)
        return _map(_SHARED[workers], fn, tasks, workers, bar)


def _map(pool: ProcessPoolExecutor, fn: Callable, tasks: Sequence[tuple], workers: int, bar: Progress) -> list:
    out = []
    for res in pool.map(fn, *zip(*tasks, strict=True), chunksize=max(1, len(tasks) // (8 * workers))):
        out.append(res)
        bar.update(1)
    return out


_CACHE: dict = {}
"""Built objects of this process by :func:`built_from` key (a worker's, or a notebook kernel's with one worker)."""


def built_from(cfg: BaseModel, *files: str | Path) -> tuple:
    """A cache key for what an object is built from: the config's content (a digest of all its values) and
    each file's path, size and modification time (or None while it is missing), so that another config, or a
    retrained model, builds anew in the same process."""
    digest = hashlib.sha256(cfg.model_dump_json().encode()).hexdigest()
    stamps = []
    for f in files:
        p = Path(f)
        st = p.stat() if p.exists() else None
        stamps.append((str(p), None if st is None else (st.st_size, st.st_mtime_ns)))
    return digest, tuple(stamps)


def one_thread() -> None:
    """Limit torch to one thread in this worker (the workers already use every core between them)."""
    torch.set_num_threads(1)


def worker_cached(key, build: Callable[[], object]):
    """``build()`` once per worker process and key (e.g. the GP predictor and the loaded controllers that
    every task of a sweep shares). The key must say everything the object is built from (:func:`built_from`)."""
    if key not in _CACHE:
        one_thread()
        _CACHE[key] = build()
    return _CACHE[key]
