"""Explore trained controllers from a notebook: load them in one line, roll them out from any start,
plot the episodes, watch them in the Rerun viewer, retrain a seed with other settings.

Example (``notebooks/00_explore.ipynb`` does this)::

    from gptd3 import explore

    lab = explore.Lab.load()                     # the pipeline's models, else scratch/'s
    eps = lab.rollout(["pid", "kanayama", "td3_1_s0"], start=(1.8, -0.3, 2.0))
    explore.table(eps)                           # one row per episode ("never" where it never settles)
    explore.plot_episodes(eps, lab.cfg)          # paths and errors, inline
    explore.show_rerun(eps, lab.cfg)             # the same episodes in an embedded Rerun viewer (and a file)
    new = lab.retrain(seed=0, overrides={"stage1.reward.k_e": 4.0})

Nothing here writes into the repository: models are read from where the pipeline (or ``make scratch``)
put them, and retraining and the viewer's recording write into the scratch workspace (or the folder given).
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from gptd3.agents.jobs import selection_path, tracking_jobs
from gptd3.agents.trackers import PolicyController, build_controllers
from gptd3.control.laws import Controller
from gptd3.core.config import Config, load_config, with_overrides
from gptd3.core.io import read_json
from gptd3.core.notebook import inline_figures, readable, resolve_params
from gptd3.core.paths import Paths, find_repo, scratch_root
from gptd3.evaluation import tracking_rollouts as tracking
from gptd3.models import gp as gp_mod
from gptd3.models.predictor import FastGPPredictor
from gptd3.rl.runner import run_jobs
from gptd3.rl.saved import load_model
from gptd3.robot.scenario import stage1_target
from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure
from gptd3.viz.layouts import record_tracking, tracking_layout
from gptd3.viz.recording import Recording

# serve the viewer from the installed rerun-notebook (same pinned version, works offline) unless told otherwise
os.environ.setdefault("RERUN_NOTEBOOK_ASSET", "serve-local")
inline_figures()

TABLE_COLUMNS = ("family", "controller", "backend", "settling_step", "iae", "final_error")
"""The columns of :func:`table`."""


def work_root(workdir: str | os.PathLike | None = None) -> Path:
    """Where exploring writes (retrained models, the viewer's recording): ``workdir``, else ``scratch/explore``."""
    return Path(workdir) if workdir is not None else scratch_root() / "explore"


def models_root(root: str | os.PathLike | None = None) -> Path:
    """Where to read trained models: ``root``, else the repository if ``dvc repro`` trained them, else
    the scratch workspace (``make scratch``)."""
    if root is not None:
        return Path(root)
    repo = find_repo()
    for candidate in (repo, scratch_root(repo)):
        if Paths(candidate).metric("stage1").is_file() and Paths(candidate).gp_models.is_file():
            return candidate
    raise FileNotFoundError(
        f"{repo}: no trained models yet; run `make reproduce` (the committed pipeline) or "
        "`make scratch` (a quick smoke-profile run into scratch/) first"
    )


@dataclass
class Lab:
    """Trained controllers and their GP models, ready to roll out.

    Attributes:
        cfg: The configuration, in the profile the models were trained with.
        params_path: The params file it was loaded from.
        paths: Where the models were read from.
        predictor: The fitted GPs (the ``gp`` backend).
        controllers: ``{family: {run name: controller}}`` of every compared family.
    """

    cfg: Config
    params_path: Path
    paths: Paths
    predictor: FastGPPredictor
    controllers: dict[str, dict[str, Controller]]

    @classmethod
    def load(cls, root: str | os.PathLike | None = None, params_path: str | os.PathLike | None = None) -> Lab:
        """Load the GPs and every controller family of the registry from ``root`` (see :func:`models_root`);
        the profile is the one the models there were trained with."""
        paths = Paths(models_root(root))
        profile = paths.read_metric("stage1")["profile"]
        params = resolve_params(params_path)
        cfg = load_config(params, profile)
        predictor = FastGPPredictor(gp_mod.load_models(paths.gp_models))
        return cls(cfg, params, paths, predictor, build_controllers(cfg, paths))

    @property
    def names(self) -> list[str]:
        """Every run name: baselines by family name, learned families one per seed (``td3_1_s0``, ...)."""
        return [run for runs in self.controllers.values() for run in runs]

    def pick(self, names: Sequence[str]) -> dict[str, dict[str, Controller]]:
        """``{family: {run: controller}}`` for run names or whole family names."""
        out: dict = {}
        for name in names:
            hits = {fam: runs for fam, runs in self.controllers.items() if name == fam or name in runs}
            if not hits:
                raise KeyError(f"{name!r}: no such controller (expected one of {', '.join(self.names)})")
            for fam, runs in hits.items():
                out.setdefault(fam, {}).update(runs if name == fam else {name: runs[name]})
        return out

    def rollout(
        self,
        names: Sequence[str] | dict,
        start: Sequence[float] | str = "untrained",
        backends: Sequence[str] = ("gp",),
        path: str | None = None,
    ) -> list[dict]:
        """Episodes of the named controllers (run or family names, or ``{family: {run: controller}}``) from
        ``start`` (a pose ``(x, y, theta)`` or the name of a test start) on each backend (``gp``,
        ``plant``, ``nominal``), on ``path`` (default ``scenario.path``). One dict per episode, with its
        metrics and ``trace`` arrays (see :func:`gptd3.evaluation.tracking_rollouts.evaluate`)."""
        ctrls = names if isinstance(names, dict) else self.pick(names)
        start = start if isinstance(start, str) else tuple(float(v) for v in start)
        return tracking.evaluate(self.cfg, ctrls, self.predictor, starts=[start], backends=backends, path=path)

    def retrain(
        self,
        seed: int = 0,
        overrides: dict | None = None,
        profile: str = "smoke",
        workdir: str | os.PathLike | None = None,
        name: str = "retrained",
    ) -> dict[str, dict[str, Controller]]:
        """Train one TD3_1 seed at ``profile``'s budget with ``overrides`` (dotted params keys) in these GP
        models; returns ``{name: {name_s<seed>: controller}}``, ready for :meth:`rollout`.

        It trains under ``workdir`` (default ``scratch/explore``), never in the repository, in the training
        dynamics the explored run's stage 03 chose (``stage1.train_dynamics`` in ``overrides`` to change it).
        """
        one_seed = {
            k: [seed]
            for k in (
                "stage1.seeds",
                "stage2.seeds",
                "evaluate.ablations.nominal_seeds",
                "evaluate.ablations.literal_seeds",
                "evaluate.ablations.no_action_seeds",
                "stage1.variant_seeds",
            )
        }
        chosen = selection_path(self.paths)
        dynamics = {"stage1.train_dynamics": read_json(chosen)["td3_1"]["chosen"] if chosen.is_file() else "mean"}
        cfg = with_overrides(load_config(self.params_path, profile), {**one_seed, **dynamics, **(overrides or {})})
        work = Paths(work_root(workdir))
        work.gp_dir.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(self.paths.gp_models, work.gp_models)
        jobs = tracking_jobs(cfg, work)
        run_jobs(jobs, workers=1, desc=f"retraining seed {seed}")
        run = f"{name}_s{seed}"
        return {name: {run: PolicyController(load_model(jobs[0].model_path), run)}}


def plot_episodes(episodes: list[dict], cfg: Config, title: str = "") -> Figure:
    """Paths (left) and position error (right) of episodes from :meth:`Lab.rollout`, one colour per family
    and shades of it per run; the legend gives each run's settling step (with the dwell)."""
    fig = new_figure(figsize=(13, 5))
    ax_xy, ax_e = fig.subplots(1, 2)
    leader = stage1_target(cfg.scenario, None)
    ax_xy.plot(leader.pos[:, 0], leader.pos[:, 1], color=palette.color_of("leader"), lw=2, label="leader / target")
    by_fam: dict[str, list[dict]] = {}
    for e in episodes:
        by_fam.setdefault(e["family"], []).append(e)
    for fam, eps in by_fam.items():
        for e, c in zip(eps, palette.shades(fam, len(eps)), strict=True):
            tr = e["trace"]
            k = "never" if e["settling_step"] is None else e["settling_step"]
            label = f"{e['controller']} ({e['backend']}): settles {k}"
            ax_xy.plot(tr["pose"][:, 0], tr["pose"][:, 1], color=c, lw=1.2, label=label)
            ax_xy.plot(*tr["pose"][0, :2], "o", color=c, ms=5)
            ax_e.plot(np.arange(len(tr["e_d"])), tr["e_d"], color=c, lw=1.2, label=e["controller"])
    sc = cfg.scenario
    ax_xy.set(aspect="equal", xlabel="x (m)", ylabel="y (m)")
    ax_xy.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax_e.axhline(sc.settle_tol_m, color="k", ls="--", lw=0.8)
    ax_e.set(yscale="log", ylim=(1e-3, 3), xlabel=f"physics step k (dt = {sc.dt_s:g} s)", ylabel="position error (m)")
    fig.suptitle(title or f"{len(episodes)} episodes (dashed: {sc.settle_tol_m:g} m tolerance)")
    fig.tight_layout()
    return fig


def table(episodes: list[dict]) -> pd.DataFrame:
    """Episodes of :meth:`Lab.rollout` as one row each (:data:`TABLE_COLUMNS`), as the stages' tables show
    them: ``never`` where a run never settles."""
    return readable(pd.DataFrame(episodes)[list(TABLE_COLUMNS)])


def show_rerun(episodes: list[dict], cfg: Config, height: int = 560, workdir: str | os.PathLike | None = None) -> None:
    """Display the episodes in a Rerun viewer embedded in the notebook (the same layout as ``stage1.rrd``),
    and under it how to see them again: the viewer is a live widget that a saved notebook does not keep, so
    the episodes are also saved to ``<workdir>/explore.rrd`` (default ``scratch/explore/``)."""
    from IPython.display import Markdown, display  # lazy: IPython exists only where Jupyter is installed

    # rerun-notebook's asset server prints three start-up lines when first imported (it has no quiet option)
    with contextlib.redirect_stdout(io.StringIO()):
        # lazy: rerun-notebook is optional and reads RERUN_NOTEBOOK_ASSET (set above) when first imported
        from rerun.notebook import Viewer

    saved = work_root(workdir) / "explore.rrd"
    saved.parent.mkdir(parents=True, exist_ok=True)
    record_tracking(episodes, cfg.scenario, saved, name="explore")
    rec = Recording(None, "explore")
    tracking_layout(rec, episodes, cfg.scenario)
    display(Viewer(recording=rec.rec, width="auto", height=height))
    shown = saved.resolve()
    with contextlib.suppress(ValueError):
        shown = shown.relative_to(Path.cwd().resolve())
    display(
        Markdown(
            "The viewer above lives only while this kernel runs; a saved notebook does not keep it. If it is "
            "empty after reopening the notebook, run this cell again, or open the same episodes, saved when "
            f"this cell ran, with `rerun {shown}` (the repository's `.venv/bin/rerun`)."
        )
    )
