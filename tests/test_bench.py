"""`make bench` runs and reports every benchmark (numbers are measured by `make bench`, not judged here)."""

from __future__ import annotations

import json

from gptd3 import bench


def test_bench_quick(tmp_path, repo, all_gps):
    from gptd3.gp import save_models

    (tmp_path / "models" / "gp").mkdir(parents=True)
    save_models(all_gps, tmp_path / "models" / "gp" / "gp_models.pt")
    out = tmp_path / "bench.json"
    bench.main(["--params", str(repo / "params.yaml"), "--root", str(tmp_path), "--quick", "--out", str(out)])
    data = json.loads(out.read_text())
    for key in (
        "gp_predict_us_fast",
        "gp_predict_us_gpytorch",
        "plant_step_us",
        "env_step_us_gp",
        "env_step_us_plant",
        "train_steps_per_s",
    ):
        assert data[key] > 0, key
