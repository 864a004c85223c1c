"""The evaluation's process pools (gptd3.evaluation.parallel) and the scratch run's stage scheduler
(gptd3.workspace): what runs where, in which order, and what a failure stops."""

from __future__ import annotations

import os
import threading
import time

import pytest

from gptd3.core import numerics
from gptd3.core.paths import STAGES, find_repo
from gptd3.evaluation import parallel
from gptd3.evaluation.parallel import pmap, shared_pools
from gptd3.workspace import run_stages, stage_needs


def pid_and_square(x: int) -> tuple[int, int]:
    time.sleep(0.05)  # long enough that both workers take tasks
    return os.getpid(), x * x


@pytest.fixture
def two_cores(monkeypatch):
    monkeypatch.setattr(numerics, "usable_cores", lambda: 2)


def test_a_shared_block_runs_every_sweep_on_the_same_processes(two_cores):
    tasks = [(i,) for i in range(6)]
    alone = pmap(pid_and_square, tasks, 2)
    with shared_pools():
        first = pmap(pid_and_square, tasks, 2)
        second = pmap(pid_and_square, tasks, 2)
        assert len(parallel._SHARED) == 1
    assert [sq for _, sq in first] == [sq for _, sq in second] == [sq for _, sq in alone] == [i * i for i in range(6)]
    first_pids = {pid for pid, _ in first}
    assert os.getpid() not in first_pids and len(first_pids) == 2
    assert {pid for pid, _ in second} <= first_pids
    assert parallel._SHARED is None  # the block's pools are shut down with it


def test_one_worker_runs_in_this_process_even_in_a_block(two_cores):
    with shared_pools():
        assert pmap(pid_and_square, [(3,)], 2) == [(os.getpid(), 9)]  # one task: one worker, no pool
        assert parallel._SHARED == {}


def test_shared_blocks_do_not_nest_and_end_on_an_error(two_cores):
    with shared_pools(), pytest.raises(RuntimeError, match="already inside"), shared_pools():
        pass
    with pytest.raises(KeyError), shared_pools():
        pmap(pid_and_square, [(1,), (2,)], 2)
        raise KeyError("a failed sweep")
    assert parallel._SHARED is None


def test_stage_needs_reads_what_each_stage_reads_from_dvc_yaml():
    needs = stage_needs(find_repo() / "dvc.yaml")
    assert set(needs) == set(STAGES)
    assert needs["synthesize"] == set()
    assert needs["fit_gp"] == {"synthesize"}
    assert {"train_stage1", "train_stage2"} <= needs["evaluate"]
    assert needs["report"] == set(STAGES) - {"report"}


class Recorder:
    """A fake ``run(stage)``: records start and end, holds each stage a moment, fails where told."""

    def __init__(self, fail: dict[str, int] | None = None) -> None:
        self.fail, self.events, self.lock, self.running, self.most = fail or {}, [], threading.Lock(), 0, 0

    def __call__(self, stage: str) -> int:
        with self.lock:
            self.events.append(("start", stage))
            self.running += 1
            self.most = max(self.most, self.running)
        time.sleep(0.05)
        with self.lock:
            self.events.append(("end", stage))
            self.running -= 1
        return self.fail.get(stage, 0)


DAG = {"a": set(), "b": {"a"}, "c": {"a"}, "d": {"b"}, "e": {"b", "c", "d"}}


def test_run_stages_starts_a_stage_only_after_what_it_needs_and_two_at_a_time():
    rec = Recorder()
    assert run_stages(DAG, rec, slots=2) == 0
    order = rec.events
    for stage, needs in DAG.items():
        start = order.index(("start", stage))
        assert all(order.index(("end", n)) < start for n in needs), (stage, order)
    assert sorted(s for kind, s in order if kind == "end") == sorted(DAG)
    assert rec.most == 2  # b and c overlap


def test_after_a_failure_nothing_new_starts_and_its_code_is_returned():
    rec = Recorder(fail={"b": 3})
    assert run_stages(DAG, rec, slots=2) == 3
    started = {s for kind, s in rec.events if kind == "start"}
    assert started == {"a", "b", "c"}  # c was already running beside b; d and e never start


def test_a_need_outside_the_pipeline_is_an_error():
    with pytest.raises(ValueError, match="x"):
        run_stages({"a": set(), "x": {"missing"}}, Recorder())


def test_the_worker_cache_builds_anew_for_another_config_or_a_changed_file(cfg, tmp_path):
    """A notebook kernel (one worker) that evaluates two configs, or a model retrained between two calls,
    gets what it asked for, not what the first call built."""
    import os

    from gptd3.core.config import with_overrides
    from gptd3.evaluation.parallel import built_from, worker_cached

    model = tmp_path / "m.zip"
    model.write_bytes(b"a")
    first = worker_cached(("t", built_from(cfg, model)), object)
    assert worker_cached(("t", built_from(cfg, model)), object) is first
    other = with_overrides(cfg, {"baselines.kanayama.k_x": 3.0})
    assert worker_cached(("t", built_from(other, model)), object) is not first
    model.write_bytes(b"bb")  # retrained: another size (and modification time)
    os.utime(model, ns=(1, 1))
    assert worker_cached(("t", built_from(cfg, model)), object) is not first
