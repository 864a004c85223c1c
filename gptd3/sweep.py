"""Sweeps: train TD3_1 (or the residual TD3_1, ``--family td3_residual``) for every combination of config
values and seeds, evaluate, summarise over seeds.

    python -m gptd3.sweep --profile smoke --seeds 0,1,2 --set stage1.td3.learning_rate=0.001,0.0003 --name lr

Every ``--set key=v1,v2,...`` (a dotted key of ``params.yaml``; values are read as YAML, so ``3``, ``0.5``,
``true`` and ``[64,64]`` are an int, a float, a bool and a list) adds an axis; the settings are their
cartesian product. All jobs (settings x seeds) go to the runner (:func:`gptd3.rl.runner.run_jobs`, local
processes or Ray, see ``docs/sweeps.md``) in one call. Models go to ``models/sweeps/<name>/<setting>/`` and
checkpoints to ``checkpoints/sweeps/<name>/`` (never the pipeline's ``models/stage1``), and an interrupted
sweep resumes from its checkpoints when rerun. Each trained policy is then evaluated from both test starts
on the GP backend, as stage 03 does, and on the validation scenarios stage 03 selects on, and
``reports/sweeps/<name>/summary.json`` and ``summary.md`` get, per setting, the per-seed settling step,
settled flag, IAE and validation settled fraction, and their medians (the validation's mean) with bootstrap
95 % intervals over seeds.

Each sweep's models folder is then one DVC-tracked output (``dvc add models/sweeps/<name>``, which writes
the pointer ``models/sweeps/<name>.dvc`` to commit): DVC runs only for that step, after the training, and
waits for the repository's lock if another sweep holds it, so sweeps run side by side and DVC itself never
runs concurrently. Outside a DVC repository (``--root`` elsewhere) or with ``--no-dvc`` this step is skipped.
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import json
import os
import re
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from gptd3.core.numerics import pin

pin()  # the stage runner's numerical paths, before numpy and torch load (the training workers inherit them)

import yaml  # noqa: E402

from gptd3.agents.jobs import tracking_jobs  # noqa: E402
from gptd3.core.config import Config, ConfigError, load_config, with_overrides  # noqa: E402
from gptd3.core.io import atomic_path, write_json  # noqa: E402
from gptd3.core.paths import Paths, find_repo  # noqa: E402
from gptd3.evaluation.ablations import ABLATIONS, ablate, ablation  # noqa: E402
from gptd3.evaluation.sweeps import Setting, add_plant_scores, evaluate_setting  # noqa: E402
from gptd3.models import gp  # noqa: E402
from gptd3.models.predictor import FastGPPredictor  # noqa: E402
from gptd3.report.sweep_summary import summary_markdown  # noqa: E402
from gptd3.rl.runner import resolve_runner, run_jobs  # noqa: E402
from gptd3.rl.train import TrainJob  # noqa: E402

STAGES = ("stage1",)
"""The stages a sweep can run (stage 1: TD3_1 in the GP virtual environment)."""

FAMILIES = {"td3_1": "default", "td3_residual": "residual"}
"""The learned stage-1 families a sweep can train, and their job variant (:data:`gptd3.agents.jobs.TRACKING_VARIANTS`):
the default TD3_1 and the residual TD3_1 on Kanayama."""


class SweepError(ValueError):
    """A one-line error in the sweep's arguments (which argument, what was expected)."""


# --------------------------------------------------------------------------------------------------
# Arguments -> settings
# --------------------------------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """``"0,1,2"`` -> ``[0, 1, 2]``."""
    try:
        seeds = [int(s) for s in text.split(",")]
    except ValueError:
        raise SweepError(f"--seeds {text!r}: expected comma-separated integers, e.g. 0,1,2") from None
    if len(set(seeds)) != len(seeds):
        raise SweepError(f"--seeds {text!r}: expected distinct seeds")
    return seeds


def parse_set(text: str) -> tuple[str, list[Any]]:
    """``"stage1.reward.k_e=2,3.5"`` -> ``("stage1.reward.k_e", [2, 3.5])``; commas inside ``[...]`` do not
    split, so ``stage1.td3.actor_hidden=[64,64],[128,128]`` gives two lists."""
    key, eq, values = text.partition("=")
    key = key.strip()
    if not eq or not key or not values.strip():
        raise SweepError(f"--set {text!r}: expected key=value[,value...], e.g. stage1.reward.k_e=2,3")
    parsed = []
    for v in _split_top_level(values):
        try:
            parsed.append(yaml.safe_load(v))
        except yaml.YAMLError:
            raise SweepError(
                f"--set {key}: {v!r}: not a value (expected a number, word, true/false or [list])"
            ) from None
    return key, parsed


def _split_top_level(values: str) -> list[str]:
    parts, depth, cur = [], 0, ""
    for ch in values:
        depth += {"[": 1, "{": 1, "]": -1, "}": -1}.get(ch, 0)
        if ch == "," and depth == 0:
            parts.append(cur.strip())
            cur = ""
        else:
            cur += ch
    return [*parts, cur.strip()]


def make_settings(
    cfg: Config, axes: Sequence[tuple[str, list[Any]]], ablations: Sequence[str] = ("paper",)
) -> list[Setting]:
    """Every combination of the axes' values (and of ``ablations``, :data:`gptd3.evaluation.ablations.ABLATIONS`)
    applied to ``cfg`` (validated: ConfigError names a bad key or value)."""
    keys = [k for k, _ in axes]
    if len(set(keys)) != len(keys):
        raise SweepError(f"--set: each key at most once, got {keys}")
    if "stage1.seeds" in keys:
        raise SweepError("--set stage1.seeds: use --seeds for the seeds")
    for name in ablations:
        try:
            ablation(name)
        except ValueError as exc:
            raise SweepError(str(exc)) from None
    if len(set(ablations)) != len(ablations):
        raise SweepError(f"--ablation: each ablation at most once, got {list(ablations)}")
    for name in ablations:
        both = sorted(set(keys) & {k for k, _ in ablation(name).overrides})
        if both:
            raise SweepError(f"--ablation {name} sets {', '.join(both)}; do not --set it too")
    combos = [dict(zip(keys, values, strict=True)) for values in itertools.product(*(v for _, v in axes))]
    named = list(ablations) != ["paper"]
    rows = [(ab, combo) for ab in ablations for combo in combos]
    labels = _labels([({"ablation": ab} if named else {}) | combo for ab, combo in rows])
    return [
        Setting(lab, combo, with_overrides(cfg, combo | dict(ablation(ab).overrides)), ab)
        for lab, (ab, combo) in zip(labels, rows, strict=True)
    ]


def _labels(combos: list[dict[str, Any]]) -> list[str]:
    """Short, file-name-safe and unique labels: ``k_e=2_lr=0.001`` (last key parts), ``base`` for none."""

    def label(combo: dict, full: bool) -> str:
        parts = [
            f"{k if full else k.rsplit('.', 1)[-1]}={v if isinstance(v, str) else json.dumps(v)}"
            for k, v in combo.items()
        ]
        return re.sub(r"[^A-Za-z0-9_.=+-]+", "-", "_".join(parts)).strip("-") or "base"

    for full in (False, True):
        labels = [label(c, full) for c in combos]
        if len(set(labels)) == len(labels):
            return labels
    return [f"{i}_{lab}" for i, lab in enumerate(labels)]


# --------------------------------------------------------------------------------------------------
# Jobs, evaluation, summary
# --------------------------------------------------------------------------------------------------


def sweep_dirs(paths: Paths, name: str) -> dict[str, Path]:
    """Where a sweep writes: its models, its checkpoints and its reports."""
    return {
        "models": paths.root / "models" / "sweeps" / name,
        "checkpoints": paths.checkpoints / "sweeps" / name,
        "reports": paths.reports / "sweeps" / name,
    }


def stage1_jobs(
    setting: Setting, paths: Paths, name: str, seeds: Sequence[int] | None = None, family: str = "td3_1"
) -> list[TrainJob]:
    """The setting's jobs of ``family`` (:data:`FAMILIES`) as stage 03 builds them, renamed and moved into
    the sweep, one per seed of ``seeds`` (default: the family's seeds in stage 03, ``stage1.seeds`` for TD3_1,
    ``stage1.variant_seeds`` for the residual).

    Other seeds than the profile's are set on the jobs rather than in the config: ``stage1.seeds`` is
    checked against other seed lists (stage 2 builds on them), and a stage-1 job depends on its seed only
    through its ``seed`` (the seeds are not in the jobs' settings)."""
    built = tracking_jobs(setting.cfg, paths, FAMILIES[family])
    if seeds is not None:
        built = [dataclasses.replace(built[0], seed=s) for s in seeds]
    built = ablate(built, ablation(setting.ablation))
    dirs = sweep_dirs(paths, name)
    return [
        dataclasses.replace(
            job,
            name=f"{family}_{setting.label}_s{job.seed}",
            out_dir=dirs["models"] / setting.label,
            ckpt_dir=dirs["checkpoints"],
        )
        for job in built
    ]


def track_with_dvc(paths: Paths, folder: Path) -> Path:
    """``dvc add`` one sweep's models folder: its content goes to the DVC cache (``dvc push`` shares it) and
    ``<folder>.dvc``, the pointer to commit, records its hash. Waits for the repository's lock instead of
    failing when another DVC command (another sweep's) holds it. Returns the pointer's path."""
    cmd = [sys.executable, "-m", "dvc", "--wait-for-lock", "add", "--quiet", str(folder.relative_to(paths.root))]
    done = subprocess.run(
        cmd, cwd=paths.root, env=os.environ | {"DVC_NO_ANALYTICS": "1"}, capture_output=True, text=True
    )
    if done.returncode != 0:
        lines = [ln.strip() for ln in (done.stderr or done.stdout).splitlines() if ln.strip()]
        raise SweepError(f"dvc add {folder.relative_to(paths.root)}: {lines[-1] if lines else 'failed'}")
    return folder.with_name(folder.name + ".dvc")


def run_sweep(
    cfg: Config,
    paths: Paths,
    name: str,
    axes: Sequence[tuple[str, list[Any]]] = (),
    seeds: Sequence[int] | None = None,
    stage: str = "stage1",
    runner: str | None = None,
    workers: int | None = None,
    dvc: bool = True,
    family: str = "td3_1",
    plant: bool = False,
    ablations: Sequence[str] = ("paper",),
    robustness: bool = True,
) -> dict:
    """Train every setting x seed in one :func:`~gptd3.rl.runner.run_jobs` call, evaluate, track the models
    with DVC (:func:`track_with_dvc`; when ``dvc`` and the root is a DVC repository), write the summary (JSON
    and Markdown, each atomically). Returns the summary."""
    if stage not in STAGES:
        raise SweepError(f"--stage {stage!r}: unknown stage (expected one of: {', '.join(STAGES)})")
    if family not in FAMILIES:
        raise SweepError(f"--family {family!r}: unknown family (expected one of: {', '.join(FAMILIES)})")
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise SweepError(f"--name {name!r}: expected letters, digits, '_', '.' or '-' (it names folders)")
    try:
        runner = resolve_runner(runner, cfg.runner)
    except ValueError as exc:
        raise SweepError(f"--{exc}") from None
    if family != "td3_1" and list(ablations) != ["paper"]:
        raise SweepError(f"--ablation: the ablations train TD3_1 (--family td3_1), not {family}")
    settings = make_settings(cfg, axes, ablations)  # every setting validated before anything trains
    paths.require(paths.gp_models, "fit_gp", "GP models")
    t0 = time.perf_counter()
    jobs = {s.label: stage1_jobs(s, paths, name, seeds, family) for s in settings}
    all_jobs = [j for js in jobs.values() for j in js]
    training = run_jobs(
        all_jobs, workers or cfg.stage1.workers, desc=f"sweep {name}", runner=runner, configured=cfg.runner
    )
    t_train = time.perf_counter() - t0
    predictor = FastGPPredictor(gp.load_models(paths.gp_models))
    evaluated = [evaluate_setting(s, jobs[s.label], predictor, family, base=cfg) for s in settings]
    if plant:
        add_plant_scores(settings, jobs, evaluated, paths, family, workers or cfg.evaluate.workers, robustness)
    models = sweep_dirs(paths, name)["models"]
    pointer = track_with_dvc(paths, models) if dvc and (paths.root / ".dvc").is_dir() else None
    summary = {
        "name": name,
        "stage": stage,
        "family": family,
        "profile": cfg.profile,
        "runner": runner,
        "keys": [k for k, _ in axes],
        "ablations": list(ablations),
        "seeds": sorted({j.seed for j in all_jobs}),
        "settings": evaluated,
        "models_dvc": None if pointer is None else str(pointer.relative_to(paths.root)),
        "training": training,
        "train_seconds": round(t_train, 1),
        "wall_seconds": round(time.perf_counter() - t0, 1),
    }
    out = sweep_dirs(paths, name)["reports"]
    write_json(out / "summary.json", summary)
    with atomic_path(out / "summary.md") as tmp:
        tmp.write_text(summary_markdown(summary))
    return summary


# --------------------------------------------------------------------------------------------------
# Command line
# --------------------------------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gptd3.sweep", description=__doc__.split("\n")[0])
    ap.add_argument("--stage", default="stage1", help=f"what to train: {', '.join(STAGES)} (default stage1)")
    ap.add_argument(
        "--family", default="td3_1", help=f"the learned family to train: {', '.join(FAMILIES)} (default td3_1)"
    )
    ap.add_argument(
        "--seeds", help="comma-separated seeds (default: the family's in stage 03, stage1.seeds or variant_seeds)"
    )
    ap.add_argument(
        "--set",
        dest="sets",
        action="append",
        default=[],
        metavar="KEY=V1,V2",
        help="a dotted params.yaml key and the values to sweep; repeat for more axes (their product is swept)",
    )
    ap.add_argument(
        "--ablation",
        default="paper",
        help=f"comma-separated TD3_1 ablations, one more axis: {', '.join(ABLATIONS)} (default paper)",
    )
    ap.add_argument("--profile", default="default", help="params.yaml profile (default, smoke, ...)")
    ap.add_argument("--name", default="sweep", help="names reports/sweeps/<name>/ and the models' folder")
    ap.add_argument(
        "--runner", help="local or ray (default: $GPTD3_RUNNER, else ray if $RAY_ADDRESS is set, else local)"
    )
    ap.add_argument("--workers", type=int, help="parallel jobs on this machine (default stage1.workers)")
    ap.add_argument("--params", default=None, help="the params file (default: the repository's params.yaml)")
    ap.add_argument("--root", default=None, help="where models/, checkpoints/ and reports/ live (default: the repo)")
    ap.add_argument("--no-dvc", action="store_true", help="do not track the sweep's models with DVC (dvc add)")
    ap.add_argument(
        "--plant",
        action="store_true",
        help="also score every policy on the true plant under the evaluate stage's test conditions (reported, "
        "never for choosing)",
    )
    ap.add_argument(
        "--no-robustness", action="store_true", help="with --plant: the test starts and grids only, no plant changes"
    )
    args = ap.parse_args(argv)
    try:
        root = Path(args.root).resolve() if args.root else find_repo()
        cfg = load_config(args.params or find_repo() / "params.yaml", args.profile)
        summary = run_sweep(
            cfg,
            Paths(root),
            args.name,
            axes=[parse_set(s) for s in args.sets],
            seeds=parse_seeds(args.seeds) if args.seeds else None,
            stage=args.stage,
            runner=args.runner,
            workers=args.workers,
            dvc=not args.no_dvc,
            family=args.family,
            plant=args.plant,
            ablations=[a.strip() for a in args.ablation.split(",")],
            robustness=not args.no_robustness,
        )
    except ConfigError as exc:
        print(f"ConfigError: {exc}", file=sys.stderr)
        return 2
    except (SweepError, FileNotFoundError) as exc:
        print(f"sweep: {exc}", file=sys.stderr)
        return 2
    print(f"{sweep_dirs(Paths(root), args.name)['reports'] / 'summary.md'}: {len(summary['settings'])} settings")
    return 0


if __name__ == "__main__":
    sys.exit(main())
