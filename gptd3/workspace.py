"""The scratch workspace that ``make lab`` opens: ``scratch/`` (git-ignored), for exploring safely.

``python -m gptd3.workspace fill`` (``make scratch``, run by ``make lab``):

* copies the tracked notebooks into ``scratch/notebooks/`` (existing copies are kept, so your edits
  survive; ``--reset`` replaces them), so JupyterLab's autosave never touches ``notebooks/``;
* runs every pipeline stage once on the smoke profile into ``scratch/`` (minutes: the README has the
  measured time; only when that run is missing or ``--reset``), so any numbered notebook opened there
  has its inputs and runs top to bottom.

Notebooks default to ``root = None``, which is this workspace; only ``dvc repro`` writes into the
repository's ``data/``, ``models/`` and ``reports/``.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from pathlib import Path

from gptd3.paths import Paths, find_repo, scratch_root
from gptd3.run import STAGES, run_stage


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


def fill(reset: bool = False) -> int:
    """Prepare the workspace (see the module docstring); returns an exit code."""
    repo = find_repo()
    scratch = scratch_root(repo)
    copied = copy_notebooks(repo, scratch, reset)
    print(f"scratch/notebooks: {len(copied)} notebook(s) copied" + (f" ({', '.join(copied)})" if copied else ""))
    if reset or not smoke_run_done(scratch):
        print("scratch/: running every stage once on the smoke profile (once; the README gives how long it takes)")
        for stage in STAGES:
            code = run_stage(stage, str(repo / "params.yaml"), "smoke", str(scratch))
            if code:
                return code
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
