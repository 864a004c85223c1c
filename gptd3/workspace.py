"""The scratch workspace that ``make lab`` opens: ``scratch/`` (git-ignored), for exploring safely.

``python -m gptd3.workspace fill`` (``make scratch``, run by ``make lab``):

* copies the tracked notebooks into ``scratch/notebooks/`` (existing copies are kept, so your edits
  survive; ``--reset`` replaces them), so JupyterLab's autosave never touches ``notebooks/``;
* runs every pipeline stage once on the smoke profile into ``scratch/`` (minutes: the README has the
  measured time; only when that run is missing or ``--reset``), so any numbered notebook opened there
  has its inputs and runs top to bottom. Stages that do not read each other's outputs run side by side,
  two at a time (:func:`run_stages`; what reads what comes from ``dvc.yaml``): one stage alone leaves a
  core idle while its kernel starts, it imports, fits and saves, so the pair finishes sooner than the
  sequence. Each stage's terminal output goes to ``scratch/reports/logs/<stage>.log``.

Notebooks default to ``root = None``, which is this workspace; only ``dvc repro`` writes into the
repository's ``data/``, ``models/`` and ``reports/``.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait
from pathlib import Path

import yaml

from gptd3.core.paths import STAGES, Paths, find_repo, scratch_root

SLOTS = 2
"""Stages run at once (each spreads its own work over the cores too; two overlap one's idle moments)."""


def copy_notebooks(repo: Path, scratch: Path, reset: bool = False) -> list[str]:
    """Copy ``notebooks/*.ipynb`` into ``scratch/notebooks/``; returns the names copied."""
    dest = scratch / "notebooks"
    dest.mkdir(parents=True, exist_ok=True)
    copied = []
    for nb in sorted((repo / "notebooks").glob("*.ipynb")):
        target = dest / nb.name
        if reset or not target.exists():
            shutil.copyfile(nb, target)
            copied.append(nb.name)
    return copied


def smoke_run_done(scratch: Path) -> bool:
    """Whether the last stage's outputs are in the workspace (the smoke run finished)."""
    return Paths(scratch).metric("claims").is_file()


def stage_needs(dvc_yaml: Path) -> dict[str, set[str]]:
    """Each stage of ``dvc.yaml`` -> the stages whose outputs it lists among its dependencies."""
    stages = yaml.safe_load(dvc_yaml.read_text())["stages"]
    owner = {  # an output is a path, or a one-key mapping of the path to its options (cache: false, ...)
        Path(o if isinstance(o, str) else next(iter(o))): name
        for name, st in stages.items()
        for o in st.get("outs", [])
    }

    def made_by(dep: str) -> set[str]:
        d = Path(dep)
        return {name for out, name in owner.items() if d == out or out in d.parents or d in out.parents}

    return {name: set().union(*(made_by(d) for d in st.get("deps", []))) - {name} for name, st in stages.items()}


def run_stages(needs: Mapping[str, set[str]], run: Callable[[str], int], slots: int = SLOTS) -> int:
    """Run every stage of ``needs`` once, each only after all the stages it needs have succeeded, at most
    ``slots`` at a time (``run(stage)`` returns an exit code and is called from worker threads; stages start
    in the order of ``needs``). After a failure no further stage starts; the running ones finish. Returns the
    first failure's code, else 0."""
    pending, done, running, failed = list(needs), set(), {}, 0
    with ThreadPoolExecutor(slots) as pool:
        while True:
            ready = [s for s in pending if needs[s] <= done] if not failed else []
            for stage in ready[: slots - len(running)]:
                pending.remove(stage)
                running[pool.submit(run, stage)] = stage
            if not running:
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                stage, code = running.pop(fut), fut.result()
                if code:
                    failed = failed or code
                else:
                    done.add(stage)
    if pending and not failed:
        raise ValueError(f"stages {', '.join(pending)} need stages that are not in the pipeline")
    return failed


def _smoke_stage(repo: Path, scratch: Path, logs: Path) -> Callable[[str], int]:
    """``run(stage)`` for :func:`run_stages`: the stage runner on the smoke profile in its own process, its
    output in ``logs/<stage>.log``; prints a line when the stage ends (the last lines of its log if it fails)."""

    def run(stage: str) -> int:
        log = logs / f"{stage}.log"
        cmd = [sys.executable, "-m", "gptd3.run", stage, "--params", str(repo / "params.yaml")]
        cmd += ["--profile", "smoke", "--root", str(scratch)]
        print(f"  {stage}: started (log: {log.relative_to(scratch.parent)})", flush=True)
        t0 = time.perf_counter()
        with log.open("w") as out:
            code = subprocess.call(cmd, stdout=out, stderr=subprocess.STDOUT, cwd=repo)
        if code:
            tail = log.read_text(errors="replace").strip().splitlines()[-5:]
            print(f"  {stage}: failed (exit {code}); the end of its log:\n    " + "\n    ".join(tail), flush=True)
        else:
            print(f"  {stage}: done in {time.perf_counter() - t0:.0f} s", flush=True)
        return code

    return run


def fill(reset: bool = False) -> int:
    """Prepare the workspace (see the module docstring); returns an exit code."""
    repo = find_repo()
    scratch = scratch_root(repo)
    copied = copy_notebooks(repo, scratch, reset)
    print(f"scratch/notebooks: {len(copied)} notebook(s) copied" + (f" ({', '.join(copied)})" if copied else ""))
    if reset or not smoke_run_done(scratch):
        print(
            f"scratch/: running every stage once on the smoke profile, up to {SLOTS} side by side "
            "(once; the README gives how long it takes)"
        )
        needs = stage_needs(repo / "dvc.yaml")
        logs = Paths(scratch).reports / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        t0 = time.perf_counter()
        code = run_stages({s: needs[s] for s in STAGES}, _smoke_stage(repo, scratch, logs))
        if code:
            print(f"scratch/: the smoke run stopped; fix the stage above and rerun `make scratch` (exit {code})")
            return code
        print(f"scratch/: smoke run done in {time.perf_counter() - t0:.0f} s")
    print("scratch/ is ready: `make lab` opens it in JupyterLab; notebooks there work on scratch/ (root = None)")
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gptd3.workspace", description=__doc__.split("\n")[0])
    ap.add_argument("action", choices=["fill"])
    ap.add_argument("--reset", action="store_true", help="replace the notebook copies and rerun the smoke run")
    args = ap.parse_args(argv)
    return fill(reset=args.reset)


if __name__ == "__main__":
    sys.exit(main())
