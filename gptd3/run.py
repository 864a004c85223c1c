"""The stage runner: ``python -m gptd3.run <stage>`` executes one pipeline stage's notebook headless.

Every ``dvc.yaml`` command is this runner. It validates ``params.yaml`` first (a bad file ends with one
``ConfigError`` line, before any kernel starts), says which stage runs, executes the notebook with
papermill into ``reports/notebooks/``, draws the stage's progress bars in this terminal (the kernel's own
output goes into the executed notebook), and on failure ends with one line naming the error and the
executed notebook to open. Before the kernel starts it pins the numerical code paths in its own
environment (:func:`gptd3.core.numerics.pin`: torch's kernels, MKL's reproducibility branch, one thread each),
which the kernel and the training workers it spawns inherit; a variable set explicitly is kept.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

from gptd3.core.config import ConfigError, load_config
from gptd3.core.numerics import pin
from gptd3.core.paths import PIPELINE_ENV, STAGES, find_repo
from gptd3.core.progress import CHANNEL_ENV, follow


def run_stage(stage: str, params: str = "params.yaml", profile: str = "auto", root: str = ".") -> int:
    """Execute one stage; returns the process exit code (0, 1: the stage failed, 2: bad params)."""
    pin()  # before the kernel (a new process, which imports torch) inherits this environment
    import papermill as pm  # lazy: papermill (and Jupyter behind it) is heavy; `--help` and ConfigError need none

    repo = find_repo()
    try:
        cfg = load_config(params, profile)
    except ConfigError as exc:
        print(f"ConfigError: {exc}", file=sys.stderr)
        return 2
    nb = STAGES[stage]
    src = repo / "notebooks" / f"{nb}.ipynb"
    out = Path(root) / "reports" / "notebooks" / f"{nb}.ipynb"
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"stage {stage}: notebooks/{nb}.ipynb, profile {cfg.profile} -> {out}", file=sys.stderr, flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        channel = Path(tmp) / "progress.jsonl"
        os.environ.update({PIPELINE_ENV: "1", CHANNEL_ENV: str(channel)})
        stop = threading.Event()
        drawer = threading.Thread(target=follow, args=(channel, stop, sys.stderr), daemon=True)
        drawer.start()
        t0 = time.perf_counter()
        try:
            pm.execute_notebook(
                str(src),
                str(out),
                parameters={"params_path": params, "profile": profile, "root": root},
                kernel_name="python3",
                progress_bar=False,
                cwd=str(Path.cwd()),
                extra_arguments=["--IPKernelApp.log_level=ERROR"],  # no kernel start-up chatter in the terminal
            )
        except pm.PapermillExecutionError as exc:
            stop.set()
            drawer.join()
            evalue = (exc.evalue or "").strip().splitlines()
            print(
                f"stage {stage} failed: {exc.ename}: {evalue[0] if evalue else ''} (executed notebook: {out})",
                file=sys.stderr,
            )
            return 1
        stop.set()
        drawer.join()
    print(f"stage {stage}: done in {time.perf_counter() - t0:.0f} s", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m gptd3.run", description=__doc__.split("\n")[0])
    ap.add_argument("stage", choices=list(STAGES))
    ap.add_argument("--params", default="params.yaml", help="the params file (default params.yaml)")
    ap.add_argument("--profile", default="auto", help="default, smoke or auto (smoke when CI is set)")
    ap.add_argument("--root", default=".", help="where data/, models/ and reports/ live (default: here)")
    args = ap.parse_args(argv)
    return run_stage(args.stage, args.params, args.profile, args.root)


if __name__ == "__main__":
    sys.exit(main())
