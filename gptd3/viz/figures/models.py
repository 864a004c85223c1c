"""Figures of stages 01-02: the samples, the GP fit (paper Fig. 6) and its calibration."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from scipy.stats import norm

from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure


def plot_samples(samples: pd.DataFrame) -> Figure:
    """Stage 01: the noisy samples over the command square, coloured by measured v and omega."""
    robots = list(dict.fromkeys(samples["robot"]))
    fig = new_figure(figsize=(2.9 * len(robots), 5.6))
    axes = fig.subplots(2, len(robots), squeeze=False, sharex=True, sharey=True)
    for j, name in enumerate(robots):
        df = samples[samples["robot"] == name]
        for i, (col, label, cmap) in enumerate(
            [("v_meas", "v (m/s)", "viridis"), ("omega_meas", "omega (rad/s)", "coolwarm")]
        ):
            ax = axes[i, j]
            sc = ax.scatter(df["u_l"], df["u_r"], c=df[col], s=10, cmap=cmap)
            fig.colorbar(sc, ax=ax, label=label, shrink=0.85)
            ax.set_title(f"{name}" if i == 0 else "")
            ax.set_aspect("equal")
            if i == 1:
                ax.set_xlabel("u_l (rad/s)")
            if j == 0:
                ax.set_ylabel("u_r (rad/s)")
    fig.suptitle(f"Stage 01: {len(samples) // len(robots)} noisy samples per robot (measured speeds)")
    fig.tight_layout()
    return fig


def plot_gp_surface(test: pd.DataFrame, pred_v: np.ndarray, samples: pd.DataFrame, robot: str) -> Figure:
    """Paper Fig. 6 analogue for one robot: true v surface, GP prediction and noisy observations.

    Args:
        test: The robot's rows of the noise-free grid test set.
        pred_v: GP mean of v on those rows (m/s).
        samples: The robot's training samples.
        robot: Its name (title).
    """
    n = int(round(math.sqrt(len(test))))
    ul = test["u_l"].to_numpy().reshape(n, n)
    ur = test["u_r"].to_numpy().reshape(n, n)
    vt = test["v_true"].to_numpy().reshape(n, n)
    vp = np.asarray(pred_v).reshape(n, n)
    fig = new_figure(figsize=(13, 4.6))
    for k, (elev, azim) in enumerate([(-82, 14), (-5, -35.4)]):  # the paper's two view points
        ax = fig.add_subplot(1, 3, k + 1, projection="3d")
        ax.plot_wireframe(ul, ur, vt, rstride=4, cstride=4, color="0.4", linewidth=0.5, label="true v")
        ax.scatter(ul[::2, ::2], ur[::2, ::2], vp[::2, ::2], s=2, color="tab:green", label="GP mean")
        ax.scatter(samples["u_l"], samples["u_r"], samples["v_meas"], s=6, color="tab:red", label="observed")
        ax.view_init(elev=elev, azim=azim)
        ax.set_xlabel("u_l")
        ax.set_ylabel("u_r")
        ax.set_zlabel("v (m/s)")
        if k == 0:
            ax.legend(loc="upper left", fontsize=7)
    ax = fig.add_subplot(1, 3, 3)
    lim = np.max(np.abs(vp - vt)) or 1.0
    im = ax.pcolormesh(ul, ur, (vp - vt) * 1000, cmap="RdBu_r", vmin=-lim * 1000, vmax=lim * 1000, shading="auto")
    ax.scatter(samples["u_l"], samples["u_r"], s=3, color="k", alpha=0.5)
    fig.colorbar(im, ax=ax, label="GP mean - true v (mm/s)")
    ax.set_aspect("equal")
    ax.set_xlabel("u_l (rad/s)")
    ax.set_ylabel("u_r (rad/s)")
    ax.set_title("error over the command plane")
    fig.suptitle(f"GP of {robot}: predicted vs true linear speed (paper Fig. 6 analogue)")
    fig.tight_layout()
    return fig


def plot_calibration(errors: dict[str, dict[str, tuple[np.ndarray, np.ndarray]]]) -> Figure:
    """Coverage of the truth by the GP's k-sigma bands vs the Gaussian nominal, per robot and output.

    Args:
        errors: robot -> output -> (errors, posterior std), arrays of equal length.
    """
    outputs = list(next(iter(errors.values())))
    z = np.linspace(0.0, 4.0, 81)
    fig = new_figure(figsize=(5.0 * len(outputs), 4.2))
    axes = fig.subplots(1, len(outputs), squeeze=False)
    for ax, out in zip(axes[0], outputs, strict=False):
        ax.plot(2 * norm.cdf(z) - 1, 2 * norm.cdf(z) - 1, "k--", lw=1, label="calibrated")
        for name, per in errors.items():
            err, std = per[out]
            ratio = np.abs(err) / np.maximum(std, 1e-300)
            observed = [(ratio <= zi).mean() for zi in z]
            ax.plot(2 * norm.cdf(z) - 1, observed, color=palette.color_of(name), label=name)
        ax.axvline(2 * norm.cdf(2) - 1, color="0.7", lw=0.8)
        ax.set_xlabel("nominal coverage of the +-z sigma band")
        ax.set_ylabel("fraction of noise-free test truth inside")
        ax.set_title(f"{out}: calibration of the latent posterior")
        ax.legend(fontsize=8)
        ax.set_xlim(0, 1)
        ax.set_ylim(0, 1)
    fig.tight_layout()
    return fig


def plot_transient(test: pd.DataFrame, mean: np.ndarray, robot: str) -> Figure:
    """The held-out truth and the GP mean against each command's steady response, for v and omega.

    On the physics plant a measured sample carries the previous command's transient: the grey cloud's
    spread around the diagonal is what no map of the current command alone can predict.
    """
    fig = new_figure(figsize=(11, 4.6))
    for j, (o, unit) in enumerate((("v", "m/s"), ("omega", "rad/s"))):
        ax = fig.add_subplot(1, 2, j + 1)
        steady = test[f"{o}_steady"].to_numpy()
        truth = test[f"{o}_true"].to_numpy()
        ax.scatter(steady, truth, s=3, color="0.6", label="measured truth (after the previous command)")
        ax.scatter(steady, mean[:, j], s=3, color=palette.color_of(robot), label="GP posterior mean")
        lim = np.abs(steady).max() * 1.05
        ax.plot([-lim, lim], [-lim, lim], color="k", lw=0.8, label="steady response")
        ms = np.mean((truth - steady) ** 2)
        noise = test[f"noise_var_{o}"].mean()
        ax.set(
            xlabel=f"steady response {o} ({unit})",
            ylabel=f"{o} ({unit})",
            title=f"{o}: transient mean square {ms / noise:.0f} × the noise variance",
        )
        ax.legend(fontsize=7, markerscale=3)
    fig.suptitle(f"{robot}: what the previous command leaves in a 0.2 s hold (held-out grid)")
    fig.tight_layout()
    return fig
