"""`make bench`: it reports exactly its declared benchmarks, and its timer measures what it says.

The numbers themselves are measured by `make bench`, never judged by a test."""

from __future__ import annotations

import json
import math

import pytest

from gptd3 import bench


def test_bench_reports_every_declared_benchmark(tmp_path, repo, all_gps):
    from gptd3.models.gp import save_models

    save_models(all_gps, tmp_path / "models" / "gp" / "gp_models.pt")
    out = tmp_path / "bench.json"
    bench.main(["--params", str(repo / "params.yaml"), "--root", str(tmp_path), "--quick", "--out", str(out)])
    data = json.loads(out.read_text())
    assert set(data) == {*bench.BENCHMARKS, "machine"}
    assert all(math.isfinite(data[k]) for k in bench.BENCHMARKS)
    assert data["machine"]["threads"] == 1


def test_median_us_is_the_mean_call_time(monkeypatch):
    """With a clock that advances 2 ms per call of the timed function, every repeat measures 2000 us."""
    clock = [0.0]
    monkeypatch.setattr(bench.time, "perf_counter", lambda: clock[0])

    def call():
        clock[0] += 0.002

    assert bench.median_us(call, number=10, repeat=3) == pytest.approx(2000.0, rel=1e-9)
