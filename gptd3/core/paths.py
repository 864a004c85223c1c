"""Where every stage reads and writes, relative to one root, and how to find the repository.

A root is one of three kinds: the repository itself (the committed results; only the pipeline writes
there, through ``dvc repro``), the git-ignored scratch workspace ``scratch/`` that ``make lab`` fills,
or any other folder (a test's temp dir). Messages about missing inputs name the command that fills
that kind of root.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

STAGES = {
    "synthesize": "01_synthesize_data",
    "fit_gp": "02_fit_gp",
    "train_stage1": "03_train_stage1",
    "train_stage2": "04_train_stage2",
    "evaluate": "05_evaluate",
    "adapt": "06_adapt",
    "state_gp": "07_state_gp",
    "report": "08_report",
}
"""Pipeline stage -> its notebook under ``notebooks/`` (one stage = one notebook = one dvc.yaml stage)."""

PIPELINE_ENV = "GPTD3_PIPELINE"
"""Set by the stage runner (:mod:`gptd3.run`): the one process allowed to write into the repository."""

METRIC_STAGE = {
    "data": "synthesize",
    "gp": "fit_gp",
    "stage1": "train_stage1",
    "stage2": "train_stage2",
    "evaluate": "evaluate",
    "state_gp": "state_gp",
    "claims": "report",
}
"""Metrics file -> the stage that writes it."""

MODEL_STAGE = {
    "gp": "fit_gp",
    "stage1": "train_stage1",
    "stage2": "train_stage2",
    "adapt": "adapt",
    "state_gp": "state_gp",
}
"""Folder under ``models/`` -> the stage that writes it."""


class InputError(ValueError):
    """A file a stage reads is truncated, corrupt, not one of this pipeline's or lacks a part the stage needs.

    The message is one line: the file, the fault (where in the file and what was expected) and the command
    that rebuilds the file, so the stage runner's one-line failure report says all of it.
    """


def find_repo(start: str | os.PathLike | None = None) -> Path:
    """The repository root: the first folder at or above ``start`` (default: the working directory)
    holding ``dvc.yaml`` and ``params.yaml``, else the checkout this package was imported from."""
    here = Path(start or Path.cwd()).resolve()
    for d in (here, *here.parents):
        if (d / "dvc.yaml").is_file() and (d / "params.yaml").is_file():
            return d
    pkg_repo = Path(__file__).resolve().parents[2]
    if (pkg_repo / "dvc.yaml").is_file():
        return pkg_repo
    raise FileNotFoundError(f"{here}: not inside the gptd3 repository (no dvc.yaml + params.yaml above it)")


def scratch_root(repo: Path | None = None) -> Path:
    """The git-ignored scratch workspace of the repository (``scratch/``)."""
    return (repo or find_repo()) / "scratch"


@dataclass(frozen=True)
class Paths:
    """File layout of the pipeline. ``data/`` and ``models/`` are DVC-managed and git-ignored;
    ``reports/`` holds the committed metrics, figures and recordings."""

    root: Path

    def __init__(self, root: str | Path = ".") -> None:
        object.__setattr__(self, "root", Path(root))

    # ------------------------------------------------------------------ what kind of root
    @property
    def kind(self) -> str:
        """``repo``, ``scratch`` or ``other``."""
        root = self.root.resolve()
        try:
            repo = find_repo(root)
        except FileNotFoundError:
            return "other"
        if root == repo:
            return "repo"
        return "scratch" if root == scratch_root(repo) else "other"

    def fill_command(self, stage: str) -> str:
        """The command that produces ``stage``'s outputs in this root."""
        return {
            "repo": f"`dvc repro {stage}`",
            "scratch": "`make scratch` (a smoke-profile run of stages 01-05 into scratch/)",
        }.get(self.kind, f"`python -m gptd3.run {stage} --root {self.root}` (or its notebook with this root)")

    def missing(self, path: Path, stage: str, what: str = "") -> str:
        """One line saying that ``path`` (written by ``stage``) is missing and how to make it."""
        return f"{path}: {what + ' ' if what else ''}not found (run {self.fill_command(stage)} first)"

    def require(self, path: Path, stage: str, what: str = "") -> Path:
        """``path`` if it exists, else FileNotFoundError naming the command that makes it."""
        if not path.exists():
            raise FileNotFoundError(self.missing(path, stage, what))
        return path

    def bad(self, path: Path, stage: str, fault: str) -> InputError:
        """The one-line error for a file of ``stage`` that is there but wrong: ``<path>: <fault> (rerun ...)``."""
        return InputError(f"{path}: {fault} (rerun the {stage} stage: {self.fill_command(stage)})")

    def read_metric(self, name: str) -> Any:
        """A metrics file of an earlier stage, e.g. ``read_metric("gp")``."""
        p = self.require(self.metric(name), METRIC_STAGE.get(name, name), "metrics")
        return json.loads(p.read_text())

    # ------------------------------------------------------------------ stage 01
    @property
    def data(self) -> Path:
        return self.root / "data"

    @property
    def samples(self) -> Path:
        """Noisy training samples, all robots (CSV)."""
        return self.data / "samples.csv"

    @property
    def test_set(self) -> Path:
        """Noise-free held-out truth on the command grid (CSV)."""
        return self.data / "test.csv"

    # ------------------------------------------------------------------ stage 02
    @property
    def gp_dir(self) -> Path:
        return self.root / "models" / "gp"

    @property
    def gp_models(self) -> Path:
        """All robots' GPs, plain tensors (``torch.load(..., weights_only=True)``)."""
        return self.gp_dir / "gp_models.pt"

    @property
    def gp_meta(self) -> Path:
        """Hyperparameters in physical units and fit information (JSON)."""
        return self.gp_dir / "meta.json"

    # ------------------------------------------------------------------ stages 03-05
    @property
    def stage1_dir(self) -> Path:
        return self.root / "models" / "stage1"

    @property
    def stage2_dir(self) -> Path:
        return self.root / "models" / "stage2"

    # ------------------------------------------------------------------ stage 06
    def adapt_dir(self, change: str) -> Path:
        """Refitted GPs and fine-tuned TD3_1 models of one changed robot."""
        return self.root / "models" / "adapt" / change

    def adapt_gp(self, change: str, n: int) -> Path:
        """The changed robot's GP after N new samples (N = 0: the stage-02 GPs)."""
        return self.gp_models if n == 0 else self.adapt_dir(change) / f"gp_n{n}.pt"

    def adapt_model(self, change: str, n: int, m: int, seed: int) -> Path:
        """TD3_1 of ``seed`` fine-tuned M steps in the GP after N new samples."""
        return self.adapt_dir(change) / f"td3_1_s{seed}_n{n}_m{m}.zip"

    # ------------------------------------------------------------------ stage 07
    def state_gp_dir(self, motors: str, inputs: str) -> Path:
        """The GPs of one motor model and ``gp.inputs``, and the TD3_1 models trained in them."""
        return self.root / "models" / "state_gp" / motors / inputs

    def state_gp_models(self, motors: str, inputs: str) -> Path:
        return self.state_gp_dir(motors, inputs) / "gp_models.pt"

    @property
    def checkpoints(self) -> Path:
        """Resumable training checkpoints (git-ignored, not a DVC output, so a rerun can resume)."""
        return self.root / "checkpoints"

    # ------------------------------------------------------------------ reports
    @property
    def reports(self) -> Path:
        return self.root / "reports"

    @property
    def figures(self) -> Path:
        return self.reports / "figures"

    @property
    def metrics(self) -> Path:
        return self.reports / "metrics"

    @property
    def recordings(self) -> Path:
        return self.reports / "recordings"

    @property
    def plots(self) -> Path:
        return self.reports / "plots"

    def metric(self, name: str) -> Path:
        """``reports/metrics/<name>.json``."""
        return self.metrics / f"{name}.json"

    @property
    def headline(self) -> Path:
        """``reports/metrics/headline.json``: the few values DVC shows (:mod:`gptd3.report.headline`)."""
        return self.metrics / "headline.json"

    def figure(self, name: str) -> Path:
        """``reports/figures/<name>.png``."""
        return self.figures / f"{name}.png"


def cause(exc: BaseException) -> str:
    """``Type: first sentence of its message`` (printable characters only): a library's error, for the
    parenthesis of an :class:`InputError` line."""
    text = "".join(c for c in str(exc) if c.isprintable() or c == "\n").strip()
    first = text.splitlines()[0].split(". ")[0] if text else ""
    return f"{type(exc).__name__}: {first}" if first else type(exc).__name__


def producer(path: str | os.PathLike) -> tuple[Paths, str] | None:
    """The root holding ``path`` and the stage that writes it, for a file under a root's ``data/`` or
    ``models/<gp|stage1|stage2|adapt>/``; None for any other file (a sweep's models, a file elsewhere)."""
    parts = Path(path).parts
    for i in range(len(parts) - 2, -1, -1):
        if parts[i] == "data" and i == len(parts) - 2:
            return Paths(Path(*parts[:i])), "synthesize"
        if parts[i] == "models" and parts[i + 1] in MODEL_STAGE and i + 1 < len(parts) - 1:
            return Paths(Path(*parts[:i])), MODEL_STAGE[parts[i + 1]]
    return None


def rebuild_hint(path: str | os.PathLike) -> str:
    """How to rebuild ``path``: ``rerun the <stage> stage: <command>``, from where the file lies."""
    found = producer(path)
    if found is None:
        return "rebuild it with the stage or sweep that wrote it"
    paths, stage = found
    return f"rerun the {stage} stage: {paths.fill_command(stage)}"
