"""Where every stage reads and writes, relative to one root (the repo root, or a test's temp dir)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class Paths:
    """File layout of the pipeline. ``data/`` and ``models/`` are DVC-managed and git-ignored;
    ``reports/`` holds the committed metrics, figures and recordings."""

    root: Path

    def __init__(self, root: str | Path = ".") -> None:
        object.__setattr__(self, "root", Path(root))

    # stage 01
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

    # stage 02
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

    # stages 03-05
    @property
    def stage1_dir(self) -> Path:
        return self.root / "models" / "stage1"

    @property
    def stage2_dir(self) -> Path:
        return self.root / "models" / "stage2"

    @property
    def ablation_dir(self) -> Path:
        return self.root / "models" / "ablations"

    @property
    def checkpoints(self) -> Path:
        """Resumable training checkpoints (git-ignored, not a DVC output, so a rerun can resume)."""
        return self.root / "checkpoints"

    # reports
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

    def metric(self, name: str) -> Path:
        """``reports/metrics/<name>.json``."""
        return self.metrics / f"{name}.json"

    def figure(self, name: str) -> Path:
        """``reports/figures/<name>.png``."""
        return self.figures / f"{name}.png"
