"""Stage 02: one batch-independent two-output GP per robot (paper eqs. 8-13), fitted with GPyTorch.

Model: inputs and outputs ``(v, omega)`` are standardised per robot. The inputs (``gp.inputs``) are the
paper's wheel command ``(u_l, u_r)`` (``command``), or the command and the twist measured on the hold
before it, ``(u_l, u_r, v_prev, omega_prev)`` (``command_and_twist``): the state of a robot whose motors do
not reach their set-points within one control period. Each output has
its own constant mean, RBF kernel (one length scale per input when ``gp.ard``) with an output scale,
and its own Gaussian noise. The outputs are independent (block-diagonal covariance, eq. 9), built as
a GPyTorch batch of two GPs turned into a multitask distribution (GPyTorch's "batch independent
multioutput GP"). Hyperparameters maximise the exact marginal log-likelihood (eqs. 10-11).

The environments call the GP millions of times: :class:`gptd3.models.predictor.FastGPPredictor` evaluates
the posterior mean and variance (eq. 13) in closed form with NumPy, batched over robots and query points.
"""

from __future__ import annotations

import functools
import pickle
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import gpytorch
import numpy as np
import pandas as pd
import torch

from gptd3.core.config import GPConfig
from gptd3.core.io import atomic_path
from gptd3.core.paths import InputError, cause, rebuild_hint

OUTPUTS = ("v", "omega")
INPUTS = {"command": ("u_l", "u_r"), "command_and_twist": ("u_l", "u_r", "v_prev", "omega_prev")}
"""``gp.inputs`` -> the sample columns the GP maps to (v, omega)."""
DTYPE = torch.float64


def inputs_named(n: int) -> str:
    """The ``gp.inputs`` of a GP with ``n`` inputs (a saved model's ``train_x`` width)."""
    for name, cols in INPUTS.items():
        if len(cols) == n:
            return name
    raise ValueError(f"a GP of {n} inputs: expected {' or '.join(str(len(c)) for c in INPUTS.values())}")


class BatchIndependentGP(gpytorch.models.ExactGP):
    """Two independent GPs (v, omega) over the inputs of ``train_x`` (see :data:`INPUTS`), as one batched
    ExactGP."""

    def __init__(self, train_x: torch.Tensor, train_y: torch.Tensor, likelihood, ard: bool = True) -> None:
        super().__init__(train_x, train_y, likelihood)
        batch = torch.Size([len(OUTPUTS)])
        self.mean_module = gpytorch.means.ConstantMean(batch_shape=batch)
        self.covar_module = gpytorch.kernels.ScaleKernel(
            gpytorch.kernels.RBFKernel(batch_shape=batch, ard_num_dims=train_x.shape[-1] if ard else None),
            batch_shape=batch,
        )

    def forward(self, x: torch.Tensor):
        mean = self.mean_module(x)
        covar = self.covar_module(x)
        return gpytorch.distributions.MultitaskMultivariateNormal.from_batch_mvn(
            gpytorch.distributions.MultivariateNormal(mean, covar)
        )


def make_likelihood(noise_floor: float) -> gpytorch.likelihoods.MultitaskGaussianLikelihood:
    """Per-output Gaussian noise, no shared global noise term."""
    return gpytorch.likelihoods.MultitaskGaussianLikelihood(
        num_tasks=len(OUTPUTS),
        has_global_noise=False,
        noise_constraint=gpytorch.constraints.GreaterThan(noise_floor),
    )


@dataclass
class FittedGP:
    """A fitted GP of one robot: the GPyTorch objects plus the standardisation constants."""

    model: BatchIndependentGP
    likelihood: gpytorch.likelihoods.MultitaskGaussianLikelihood
    x_mean: torch.Tensor  # (D,) one per input
    x_std: torch.Tensor  # (D,)
    y_mean: torch.Tensor  # (2,)
    y_std: torch.Tensor  # (2,)
    ard: bool
    noise_floor: float
    final_mll: float = float("nan")

    @property
    def inputs(self) -> str:
        """Its ``gp.inputs`` (from the width of its training inputs)."""
        return inputs_named(self.model.train_inputs[0].shape[-1])

    @property
    def columns(self) -> tuple[str, ...]:
        """The sample columns it maps (``INPUTS[self.inputs]``)."""
        return INPUTS[self.inputs]

    def predict(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """GPyTorch's own posterior of the latent (v, omega) at inputs ``u`` ``(Q, D)`` (:attr:`columns`).

        Returns:
            ``(mean, var)``, each ``(Q, 2)`` in physical units (m/s, rad/s and their squares).
        """
        self.model.eval()
        self.likelihood.eval()
        x = (torch.tensor(np.asarray(u), dtype=DTYPE) - self.x_mean) / self.x_std
        with torch.no_grad():
            post = self.model(x)
            mean = post.mean * self.y_std + self.y_mean
            var = post.variance * self.y_std**2
        return mean.numpy(), var.numpy()

    def predict_mean(self, u: np.ndarray) -> np.ndarray:
        """GPyTorch's posterior mean only (variances skipped) at inputs ``(Q, D)``, ``(Q, 2)`` in m/s and
        rad/s."""
        x = (torch.tensor(np.asarray(u), dtype=DTYPE) - self.x_mean) / self.x_std
        with torch.no_grad(), gpytorch.settings.skip_posterior_variances():
            return (self.model(x).mean * self.y_std + self.y_mean).numpy()

    def state(self) -> dict[str, torch.Tensor]:
        """Everything needed to rebuild the model, as plain tensors (``weights_only`` loadable)."""
        s = {f"model.{k}": v.detach().clone() for k, v in self.model.state_dict().items()}
        s.update({f"likelihood.{k}": v.detach().clone() for k, v in self.likelihood.state_dict().items()})
        s.update(
            train_x=self.model.train_inputs[0].detach().clone(),
            train_y=self.model.train_targets.detach().clone(),
            x_mean=self.x_mean,
            x_std=self.x_std,
            y_mean=self.y_mean,
            y_std=self.y_std,
            ard=torch.tensor(self.ard),
            noise_floor=torch.tensor(self.noise_floor, dtype=DTYPE),
        )
        return s

    @classmethod
    def from_state(cls, s: dict[str, torch.Tensor]) -> FittedGP:
        """Rebuild from :meth:`state`."""
        noise_floor = float(s["noise_floor"])
        lik = make_likelihood(noise_floor).to(DTYPE)
        model = BatchIndependentGP(s["train_x"], s["train_y"], lik, ard=bool(s["ard"])).to(DTYPE)
        model.load_state_dict({k[6:]: v for k, v in s.items() if k.startswith("model.")})
        lik.load_state_dict({k[11:]: v for k, v in s.items() if k.startswith("likelihood.")})
        model.eval()
        lik.eval()
        return cls(model, lik, s["x_mean"], s["x_std"], s["y_mean"], s["y_std"], bool(s["ard"]), noise_floor)

    def hyperparameters(self) -> dict[str, dict[str, float | dict[str, float]]]:
        """Hyperparameters per output in physical units: a length scale per input column in that input's
        units (rad/s for commands, m/s and rad/s for the previous twist; one shared, in standardised units,
        without ARD), variances in output^2."""
        ls = self.model.covar_module.base_kernel.lengthscale.detach().reshape(len(OUTPUTS), -1)
        out = {}
        for j, name in enumerate(OUTPUTS):
            ys2 = float(self.y_std[j] ** 2)
            scales = (ls[j] * self.x_std[: ls.shape[1]]).tolist() if ls.shape[1] > 1 else ls[j].tolist()
            out[name] = {
                "lengthscale": dict(zip(self.columns if ls.shape[1] > 1 else ("shared",), scales, strict=True)),
                "signal_var": float(self.model.covar_module.outputscale.detach()[j]) * ys2,
                "noise_var": float(self.likelihood.task_noises.detach()[j]) * ys2,
            }
        return out


def fit_one(u: np.ndarray, y: np.ndarray, gcfg: GPConfig) -> FittedGP:
    """Fit one robot's GP by maximising the exact marginal log-likelihood with Adam.

    Args:
        u: ``(N, D)`` inputs: wheel commands (rad/s), with ``command_and_twist`` then the previous twist.
        y: ``(N, 2)`` measured ``(v, omega)``.
        gcfg: Fitting settings.
    """
    torch.manual_seed(gcfg.seed)
    torch.set_num_threads(1)  # same result on any machine, and no oversubscription beside other stages
    x = torch.tensor(u, dtype=DTYPE)
    t = torch.tensor(y, dtype=DTYPE)
    x_mean, x_std = x.mean(0), x.std(0)
    y_mean, y_std = t.mean(0), t.std(0)
    xs, ys = (x - x_mean) / x_std, (t - y_mean) / y_std
    lik = make_likelihood(gcfg.noise_floor).to(DTYPE)
    model = BatchIndependentGP(xs, ys, lik, ard=gcfg.ard).to(DTYPE)
    mll = optimise(model, lik, xs, ys, gcfg.learning_rate, gcfg.iterations)
    return FittedGP(model, lik, x_mean, x_std, y_mean, y_std, gcfg.ard, gcfg.noise_floor, mll)


def optimise(model, lik, xs, ys, learning_rate: float, iterations: int, seed: int | None = None) -> float:
    """Maximise the exact marginal log-likelihood of ``model`` (and ``lik``'s noise) on standardised data
    with Adam from wherever its hyperparameters are; leaves both in eval mode and returns the final
    marginal log-likelihood."""
    if seed is not None:
        torch.manual_seed(seed)
    model.train()
    lik.train()
    opt = torch.optim.Adam(model.parameters(), lr=learning_rate)  # includes the likelihood's noise
    mll = gpytorch.mlls.ExactMarginalLogLikelihood(lik, model)
    loss = torch.tensor(float("nan"))
    for _ in range(iterations):
        opt.zero_grad()
        loss = -mll(model(xs), ys)
        loss.backward()
        opt.step()
    model.eval()
    lik.eval()
    return -float(loss.detach())


def fit_all(samples: pd.DataFrame, gcfg: GPConfig, robots: Sequence[str]) -> tuple[dict[str, FittedGP], float]:
    """Fit every robot's GP from the stage-01 samples (inputs: ``gp.inputs``). Returns the models and the
    wall time (s)."""
    t0 = time.perf_counter()
    models = {}
    for name in robots:
        df = samples[samples["robot"] == name]
        if df.empty:
            raise ValueError(f"samples: no rows for robot {name!r} (rerun the synthesize stage)")
        models[name] = fit_one(df[list(INPUTS[gcfg.inputs])].to_numpy(), df[["v_meas", "omega_meas"]].to_numpy(), gcfg)
    return models, time.perf_counter() - t0


def save_models(models: dict[str, FittedGP], path: str | Path) -> None:
    """Save every robot's GP to one ``torch.save`` file of plain tensors (atomic)."""
    state = {name: m.state() for name, m in models.items()}
    with atomic_path(path) as tmp:
        torch.save(state, tmp)


def load_models(path: str | Path, robots: Sequence[str] = ()) -> dict[str, FittedGP]:
    """Load :func:`save_models` output with ``weights_only=True``, checked: a truncated, corrupt or foreign
    file, a robot of ``robots`` without a GP, or a GP state whose keys or shapes are not those this code
    saves, ends in one :class:`~gptd3.core.paths.InputError` line naming the file, the fault and the command
    that rebuilds it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: GP models not found (run the fit_gp stage first)")
    try:
        state = torch.load(path, weights_only=True)
    except pickle.UnpicklingError:
        raise _bad(path, "holds objects other than plain tensors (not a GP models file of this pipeline)") from None
    except Exception as exc:  # torch raises RuntimeError, OSError, EOFError, KeyError ... by the fault
        raise _bad(path, f"truncated or corrupt, torch.load fails ({cause(exc)})") from None
    if not isinstance(state, dict) or not all(isinstance(s, dict) for s in state.values()):
        raise _bad(path, f"expected a dict of robot name -> GP state, got {type(state).__name__}")
    missing = [r for r in robots if r not in state]
    if missing:
        raise _bad(path, f"no GP for robot {missing[0]!r} (it holds {', '.join(map(repr, state)) or 'none'})")
    for name, s in state.items():
        fault = _state_fault(s)
        if fault:
            raise _bad(path, f"robot {name!r}: {fault}")
    try:
        return {name: FittedGP.from_state(s) for name, s in state.items()}
    except Exception as exc:  # a state that passed the checks and still does not rebuild
        raise _bad(path, f"a GP state does not rebuild ({cause(exc)})") from None


def _bad(path: Path, fault: str) -> InputError:
    return InputError(f"{path}: {fault} ({rebuild_hint(path)})")


@functools.cache
def _template_shapes(ard: bool, n_inputs: int) -> dict[str, tuple[int, ...]]:
    """Key -> shape of a :meth:`FittedGP.state` (those that do not depend on the number of samples)."""
    x = torch.zeros(3, n_inputs, dtype=DTYPE)
    lik = make_likelihood(1e-6).to(DTYPE)
    model = BatchIndependentGP(x, torch.zeros(3, len(OUTPUTS), dtype=DTYPE), lik, ard=ard).to(DTYPE)
    y0 = torch.zeros(len(OUTPUTS), dtype=DTYPE)
    fg = FittedGP(model, lik, x[0], x[0], y0, y0, ard, 1e-6)
    return {k: tuple(v.shape) for k, v in fg.state().items() if k not in ("train_x", "train_y")}


def _state_fault(s: dict) -> str:
    """What is wrong with one robot's saved GP state (a key, a shape, a non-finite value), or ``""``."""
    if not isinstance(s.get("ard"), torch.Tensor):
        return "missing tensor 'ard'"
    x = s.get("train_x")
    widths = sorted({len(c) for c in INPUTS.values()})
    if not isinstance(x, torch.Tensor) or x.ndim != 2 or x.shape[1] not in widths:
        got = tuple(x.shape) if isinstance(x, torch.Tensor) else "missing"
        return f"tensor 'train_x': expected shape (N, {' or '.join(map(str, widths))}), got {got}"
    d = int(x.shape[1])
    expected = {**_template_shapes(bool(s["ard"]), d), "train_x": ("N", d), "train_y": ("N", len(OUTPUTS))}
    for key, shape in expected.items():
        v = s.get(key)
        if not isinstance(v, torch.Tensor):
            return f"missing tensor {key!r}"
        got = tuple(v.shape)
        if len(got) != len(shape) or any(e not in ("N", g) for e, g in zip(shape, got, strict=True)):
            return f"tensor {key!r}: expected shape ({', '.join(map(str, shape))}), got {got}"
        if "_constraint." not in key and v.is_floating_point() and not bool(torch.isfinite(v).all()):
            return f"tensor {key!r}: expected finite values"  # (constraint bounds may be infinite)
    if len(s["train_x"]) != len(s["train_y"]) or len(s["train_x"]) == 0:
        return f"train_x, train_y: expected the same number > 0 of rows, got {len(s['train_x'])}, {len(s['train_y'])}"
    return ""


def accuracy_metrics(models: dict[str, FittedGP], test: pd.DataFrame) -> dict:
    """GP accuracy on the noise-free held-out set, in the shape of ``reports/metrics/gp.json``.

    Per robot: MSE (physical units), NMSE = MSE / var(truth), the mean sensor-noise variance on the same
    inputs, and the fraction of test points whose truth lies within 2 posterior (latent) std; and, where the
    test set has each command's steady response, the MSE against it (``mse_steady_*``) and the mean square
    by which the measured truth differs from it (``history_ms_*``: the previous command's transient).
    Top level: the means over robots.
    """
    per = {}
    for name, fg in models.items():
        df = test[test["robot"] == name]
        mean, var = fg.predict(df[list(fg.columns)].to_numpy())
        row = {}
        for j, o in enumerate(OUTPUTS):
            truth = df[f"{o}_true"].to_numpy()
            err = mean[:, j] - truth
            row[f"mse_{o}"] = float(np.mean(err**2))
            row[f"nmse_{o}"] = float(np.mean(err**2) / np.var(truth))
            row[f"noise_var_{o}"] = float(df[f"noise_var_{o}"].mean())
            row[f"coverage_2sigma_{o}"] = float(np.mean(np.abs(err) <= 2.0 * np.sqrt(var[:, j])))
            if f"{o}_steady" in df:
                steady = df[f"{o}_steady"].to_numpy()
                row[f"mse_steady_{o}"] = float(np.mean((mean[:, j] - steady) ** 2))
                row[f"history_ms_{o}"] = float(np.mean((truth - steady) ** 2))
        per[name] = row
    stats = ("mse", "nmse", "noise_var") + (("mse_steady", "history_ms") if "v_steady" in test else ())
    keys = [f"{m}_{o}" for m in stats for o in OUTPUTS]
    out: dict = {"per_robot": per}
    out.update({k: float(np.mean([per[n][k] for n in per])) for k in keys})
    return out
