"""Figure of stage 07: the state-aware GP against the paper's, on each motor model."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from gptd3.viz import palette
from gptd3.viz.figures.common import new_figure

_LABELS = {"command": "(u_l, u_r) (paper)", "command_and_twist": "(u_l, u_r, v_prev, ω_prev)"}
_HATCH = {"command": "", "command_and_twist": "//"}
_OUTPUTS = (("v", "v"), ("omega", "ω"))


def _errors(ax: Axes, per_inputs: dict, motors: str) -> None:
    """One-step MSE over the noise variance, per robot and output, one bar per GP."""
    inputs = list(per_inputs)
    robots = list(per_inputs[inputs[0]]["one_step"])
    x = np.arange(len(robots) * len(_OUTPUTS))
    width = 0.8 / len(inputs)
    for k, i in enumerate(inputs):
        one = per_inputs[i]["one_step"]
        vals = [one[r][o]["mse_over_noise"] for r in robots for o, _ in _OUTPUTS]
        color = "0.75" if k == 0 else "tab:green"
        ax.bar(x + k * width, vals, width, hatch=_HATCH[i], color=color, label=_LABELS[i])
    ax.axhline(1.0, color="k", ls="--", lw=0.8)
    ax.set_yscale("log")
    ticks = [f"{r.split('_')[-1]}:{label}" for r in robots for _, label in _OUTPUTS]
    ax.set_xticks(x + width * (len(inputs) - 1) / 2, ticks, fontsize=7)
    ax.set_ylabel("one-step MSE / noise variance")
    ax.set_title(f"{motors} motors: held-out one-step error (robot:output)")
    ax.legend(fontsize=7)


def _control(ax: Axes, control: dict, motors: str) -> None:
    """Settled fraction on the true plant per controller and GP: both test starts, then each grid path."""
    bars = [(i, f) for i in control for f in control[i]]
    grid_paths = list(control[bars[0][0]][bars[0][1]]["grid"])
    cols = ["origin", "untrained", *[f"grid: {p}" for p in grid_paths]]
    width = 0.8 / len(bars)
    for k, (i, f) in enumerate(bars):
        s = control[i][f]
        vals = [s["starts"][c]["settled_fraction"] for c in ("origin", "untrained")]
        vals += [s["grid"][p]["settled_fraction"] for p in grid_paths]
        x = np.arange(len(cols)) + k * width
        ax.bar(
            x,
            vals,
            width,
            color=palette.color_of(f),
            hatch=_HATCH[i],
            edgecolor="k",
            lw=0.4,
            label=f"{f} on {_LABELS[i]}",
        )
    ax.set_xticks(np.arange(len(cols)) + width * (len(bars) - 1) / 2, cols)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("settled fraction, true plant")
    ax.set_title(f"{motors} motors: control on each GP")
    ax.legend(fontsize=7)


def plot_state_gp(metrics: dict) -> Figure:
    """Per motor model (rows): each GP's one-step held-out MSE over the sensor-noise variance per robot and
    output (log scale; the dashed line is the noise), and the settled fraction on the true plant of GP-MPPI
    (and TD3_1, where trained) on each GP, from both test starts and over the figure-eight grid."""
    motors = metrics["motors"]
    fig = new_figure(figsize=(13, 3.4 * len(motors)), layout="constrained")
    axes = fig.subplots(len(motors), 2, squeeze=False)
    for row, m in enumerate(motors):
        _errors(axes[row, 0], metrics["gp"][m], m)
        _control(axes[row, 1], metrics["control"][m], m)
    return fig
