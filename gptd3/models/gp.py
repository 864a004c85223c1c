"""Stage 02: one batch-independent two-output GP per robot (paper eqs. 8-13), and a fast predictor.

Model: inputs and outputs ``(v, omega)`` are standardised per robot. The inputs (``gp.inputs``) are the
paper's wheel command ``(u_l, u_r)`` (``command``), or the command and the twist measured on the hold
before it, ``(u_l, u_r, v_prev, omega_prev)`` (``command_and_twist``): the state of a robot whose motors do
not reach their set-points within one control period. Each output has
its own constant mean, RBF kernel (one length scale per input when ``gp.ard``) with an output scale,
and its own Gaussian noise. The outputs are independent (block-diagonal covariance, eq. 9), built as
a GPyTorch batch of two GPs turned into a multitask distribution (GPyTorch's "batch independent
multioutput GP"). Hyperparameters maximise the exact marginal log-likelihood (eqs. 10-11).

The environments call the GP millions of times, so :class:`FastGPPredictor` evaluates the posterior
mean and variance (eq. 13) in closed form with NumPy from precomputed ``alpha = (K + s^2 I)^-1 y`` and
the Cholesky factor of ``K + s^2 I``, batched over robots and query points.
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
from scipy.linalg import cho_solve, solve_triangular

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


class FastGPPredictor:
    """Closed-form GP posterior for a batch of robots, in NumPy (float64).

    For robot r and output o, with standardised training inputs X (N x 2), length scales l, output
    scale s_f^2, constant mean m and noise s_n^2 (paper eq. 13)::

        k(a, b) = s_f^2 exp(-|(a - b) / l|^2 / 2)
        mean(u) = m + k(u, X) alpha,               alpha = (K + s_n^2 I)^-1 (y - m)
        var(u)  = s_f^2 - |L^-1 k(X, u)|^2,        L L^T = K + s_n^2 I

    A query is a row of the GP's inputs (:data:`INPUTS`): the wheel command ``(u_l, u_r)``, with
    ``command_and_twist`` followed by the previous twist ``(v_prev, omega_prev)``; :attr:`n_inputs` says
    which, and every robot of one predictor has the same inputs.

    Args:
        models: Robot name -> fitted GP; the predictor's robot index follows ``names``.
        names: Robots in batch order (default: the dict's order).
    """

    def __init__(self, models: dict[str, FittedGP], names: Sequence[str] | None = None) -> None:
        self.names = tuple(names or models)
        kinds = {models[n].inputs for n in self.names}
        if len(kinds) != 1:
            raise ValueError(f"FastGPPredictor: the robots' GPs have different inputs ({sorted(kinds)})")
        self.inputs = kinds.pop()
        """``gp.inputs`` of every robot's GP."""
        self.n_inputs = len(INPUTS[self.inputs])
        """Width of a query row."""
        xs, alphas, chols, ls, sf2, mean, xm, xsd, ym, ysd, noises = [], [], [], [], [], [], [], [], [], [], []
        for name in self.names:
            fg = models[name]
            x = fg.model.train_inputs[0].detach()  # (N, 2) standardised
            y = fg.model.train_targets.detach()  # (N, 2) standardised
            cov = fg.model.covar_module
            lscale = cov.base_kernel.lengthscale.detach().reshape(len(OUTPUTS), -1)
            lscale = lscale.expand(len(OUTPUTS), self.n_inputs)  # (2, D)
            outscale = cov.outputscale.detach()  # (2,)
            m = fg.model.mean_module.constant.detach().reshape(len(OUTPUTS))  # (2,)
            noise = fg.likelihood.task_noises.detach().reshape(len(OUTPUTS))  # (2,)
            with torch.no_grad():
                k = cov(x).to_dense()  # (2, N, N)
            eye = torch.eye(x.shape[0], dtype=DTYPE)
            chol = torch.linalg.cholesky(k + noise[:, None, None] * eye)
            resid = (y.T - m[:, None]).unsqueeze(-1)  # (2, N, 1)
            alpha = torch.cholesky_solve(resid, chol).squeeze(-1)  # (2, N)
            xs.append(x.numpy())
            alphas.append(alpha.numpy())
            chols.append(chol.numpy())
            ls.append(lscale.numpy())
            sf2.append(outscale.numpy())
            mean.append(m.numpy())
            xm.append(fg.x_mean.numpy())
            xsd.append(fg.x_std.numpy())
            ym.append(fg.y_mean.numpy())
            ysd.append(fg.y_std.numpy())
            noises.append(noise.numpy())
        ls_arr = np.stack(ls)  # (R, 2 outputs, 2 dims)
        self._xl = np.stack(xs)[:, None, :, :] / ls_arr[:, :, None, :]  # (R, O, N, D): X scaled per output
        self._xl_sq = np.sum(self._xl**2, axis=-1)  # (R, O, N)
        self._inv_ls = 1.0 / ls_arr  # (R, O, D)
        self._alpha_sf2 = np.stack(alphas) * np.stack(sf2)[:, :, None]  # (R, O, N)
        self._chol = np.stack(chols)  # (R, O, N, N)
        self._sf2 = np.stack(sf2)  # (R, O)
        self._m = np.stack(mean)
        self._xm, self._xs = np.stack(xm), np.stack(xsd)  # (R, D)
        self._ym, self._ys = np.stack(ym), np.stack(ysd)  # (R, O)
        self._noise = np.stack(noises)  # (R, O) likelihood noise variance (standardised units)
        self._cache: dict[bytes, tuple[np.ndarray, ...]] = {}
        self._planning: dict[int, tuple] = {}

    def __len__(self) -> int:
        return len(self.names)

    def index(self, names: Sequence[str]) -> np.ndarray:
        """Batch indices of robots by name."""
        try:
            return np.array([self.names.index(n) for n in names], dtype=int)
        except ValueError as exc:
            raise KeyError(f"no GP for robot in {list(names)}; fitted: {list(self.names)}") from exc

    def _kernel(self, u: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Scaled kernel rows exp(-d^2/2) of shape (B, O, Q, N) for commands u (B, Q, 2)."""
        z = (u - self._xm[idx][:, None, :]) / self._xs[idx][:, None, :]  # (B, Q, D)
        zl = z[:, None, :, :] * self._inv_ls[idx][:, :, None, :]  # (B, O, Q, D)
        xl = self._xl[idx]  # (B, O, N, D)
        d2 = np.sum(zl**2, -1)[..., None] + self._xl_sq[idx][:, :, None, :] - 2.0 * zl @ np.swapaxes(xl, -1, -2)
        return np.exp(-0.5 * np.maximum(d2, 0.0))

    def _gathered(self, idx: np.ndarray) -> tuple:
        """Per-batch constants for one query per robot, cached by robot index tuple (the env hot path):
        ``(xd, a, b, w, const)`` with ``xd`` the scaled training inputs, one contiguous ``(B, O, N)`` array
        per input dimension.

        Standardisation, length scales, the 1/2 of the exponent, the output scale and the output
        de-standardisation are folded in, so a call is a handful of small array operations.
        """
        key = idx.tobytes()
        c = self._cache.get(key)
        if c is None:
            h = np.sqrt(0.5)
            xl = self._xl[idx] * h  # (B, O, N, D)
            a = h * self._inv_ls[idx] / self._xs[idx][:, None, :]  # (B, O, D)
            b = -self._xm[idx][:, None, :] * a
            w = self._alpha_sf2[idx] * self._ys[idx][:, :, None]  # (B, O, N)
            const = self._m[idx] * self._ys[idx] + self._ym[idx]  # (B, O)
            xd = tuple(np.ascontiguousarray(xl[..., d]) for d in range(self.n_inputs))
            c = (xd, a, b, w, const)
            self._cache[key] = c
        return c

    def mean(self, u: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Posterior mean of (v, omega).

        Args:
            u: ``(B, D)`` queries (inputs of :attr:`n_inputs`), one for each of B robots, or ``(B, Q, D)``: Q
                query points each.
            idx: ``(B,)`` robot indices (see :meth:`index`).

        Returns:
            ``(B, 2)`` (or ``(B, Q, 2)``) means in m/s and rad/s.
        """
        idx = np.asarray(idx, dtype=int)
        u = np.asarray(u, dtype=float)
        if u.ndim == 3:
            k = self._kernel(u, idx)  # (B, O, Q, N)
            mu = np.einsum("boqn,bon->bqo", k, self._alpha_sf2[idx]) + self._m[idx][:, None, :]
            return mu * self._ys[idx][:, None, :] + self._ym[idx][:, None, :]
        if len(idx) > self.CHUNK and np.all(idx == idx[0]):
            return self._mean_one_robot(u, int(idx[0]))
        xd, a, b, w, const = self._gathered(idx)
        z = u[:, None, :] * a + b  # (B, O, D) scaled query
        d2 = None
        for d, x in enumerate(xd):
            diff = x - z[:, :, d : d + 1]
            d2 = diff * diff if d2 is None else d2 + diff * diff
        k = np.exp(-d2)  # (B, O, N)
        return np.einsum("bon,bon->bo", k, w) + const

    CHUNK = 128
    """Query rows per block of :meth:`_mean_one_robot` (its temporaries then stay in the CPU cache)."""

    def _mean_one_robot(self, u: np.ndarray, r: int) -> np.ndarray:
        """:meth:`mean` of many ``(B, 2)`` queries of one robot (MPPI's samples, a batch of episodes): the
        robot's constants broadcast instead of gathered B times, in cache-sized blocks. Every row is
        computed with the same operations in the same order as by the general path, so the result is
        the same to the bit (tests/test_batch.py)."""
        xd, a, b, w, const = self._gathered(np.array([r]))  # (1, O, N) ...
        out = np.empty((len(u), len(OUTPUTS)))
        for s in range(0, len(u), self.CHUNK):
            z = u[s : s + self.CHUNK, None, :] * a + b
            acc = xd[0] - z[:, :, 0:1]
            acc *= acc
            for d in range(1, len(xd)):
                diff = xd[d] - z[:, :, d : d + 1]
                diff *= diff
                acc += diff
            np.negative(acc, out=acc)
            np.exp(acc, out=acc)
            out[s : s + self.CHUNK] = np.einsum("bon,on->bo", acc, w[0]) + const
        return out

    def planning_mean(self, u: np.ndarray, r: int) -> np.ndarray:
        """Posterior mean of (v, omega) of robot ``r`` at ``(Q, D)`` queries, for a planner's rollouts.

        The squared distance is expanded, ``-|z - x|^2 = 2 z.x - |x|^2 - |z|^2``, so that its cross term is
        one matrix product per output: about twice as fast as :meth:`mean` at a few hundred queries and
        equal to it to about 1e-12 (m/s, rad/s). Deterministic for a given ``u`` (call it once per
        episode's samples and a batch of episodes plans as each alone)."""
        c = self._planning.get(r)
        if c is None:
            xd, a, b, w, const = self._gathered(np.array([r]))
            xt = []
            for o in range(len(OUTPUTS)):
                sq = xd[0][0, o] ** 2
                for x in xd[1:]:
                    sq = sq + x[0, o] ** 2
                xt.append(np.vstack([*(2 * x[0, o] for x in xd), -sq]))  # (D + 1, N)
            c = self._planning[r] = (a[0], b[0], xt, w[0], const[0])
        a, b, xt, w, const = c
        z = u[:, None, :] * a + b  # (Q, O, D) scaled queries
        out = np.empty((len(u), len(OUTPUTS)))
        ones = np.ones((len(u), 1))
        for o in range(len(OUTPUTS)):
            zo = z[:, o, :]
            e = np.hstack([zo, ones]) @ xt[o]  # (Q, N): 2 z.x - |x|^2
            e -= (zo**2).sum(1)[:, None]
            np.exp(e, out=e)
            out[:, o] = e @ w[o]
        return out + const

    def mean_var(self, u: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and latent variance at ``(B, Q, D)`` queries, both ``(B, Q, 2)`` in physical units
        (see :meth:`mean`)."""
        u3 = np.asarray(u, dtype=float)
        k = self._kernel(u3, idx)  # (B, O, Q, N)
        mu = np.einsum("boqn,bon->bqo", k, self._alpha_sf2[idx]) + self._m[idx][:, None, :]
        ks = k * self._sf2[idx][:, :, None, None]  # (B, O, Q, N)

        var = np.empty(mu.shape)
        for b, r in enumerate(idx):
            for o in range(len(OUTPUTS)):
                w = solve_triangular(self._chol[r, o], ks[b, o].T, lower=True)  # (N, Q)
                var[b, :, o] = self._sf2[r, o] - np.sum(w**2, axis=0)
        ys = self._ys[idx][:, None, :]
        return mu * ys + self._ym[idx][:, None, :], np.maximum(var, 0.0) * ys**2


class PosteriorSample:
    """One function drawn from every robot's GP posterior, evaluated consistently wherever it is queried.

    Pathwise conditioning (Matheron's rule; Wilson et al., "Efficiently sampling functions from Gaussian
    process posteriors", ICML 2020): a prior function ``f`` from random Fourier features of the RBF kernel
    (Rahimi and Recht 2007) is moved onto the data by the posterior mean's update of its own residual::

        f_post(z) = mean(z) + f(z) - k(z, X) (K + s_n^2 I)^-1 (f(X) + eps),     eps ~ N(0, s_n^2 I)

    So ``f_post`` is a draw from the posterior (up to the feature approximation of the prior): close to the
    mean where the GP has data, spread by its posterior variance where it has none, and one function for a
    whole episode (not independent noise per query).

    Args:
        predictor: The fitted GPs.
        rng: Generator of the draw.
        n_features: Random Fourier features per robot and output.
    """

    def __init__(self, predictor: FastGPPredictor, rng: np.random.Generator, n_features: int = 256) -> None:
        p = predictor
        r, o, n, d = p._xl.shape
        self.predictor = p
        self.names = p.names
        # prior f(z) = sqrt(2 s_f^2 / F) sum_j w_j cos(omega_j . (z / l) + b_j), per robot and output
        self._omega = rng.standard_normal((r, o, n_features, d)) * p._inv_ls[:, :, None, :]  # (R, O, F, D)
        self._phase = rng.uniform(0.0, 2.0 * np.pi, (r, o, n_features))
        self._w = rng.standard_normal((r, o, n_features)) * np.sqrt(2.0 * p._sf2 / n_features)[:, :, None]
        x = p._xl[:, 0] / p._inv_ls[:, 0, None, :]  # (R, N, D) standardised training inputs
        f_x = self._prior(np.broadcast_to(x[:, None], (r, o, n, d)), np.arange(r))  # (R, O, N)
        eps = rng.standard_normal((r, o, n)) * np.sqrt(p._noise)[:, :, None]
        rhs = (f_x + eps)[..., None]

        beta = np.empty((r, o, n))
        for i in range(r):
            for j in range(o):
                beta[i, j] = cho_solve((p._chol[i, j], True), rhs[i, j])[:, 0]
        self._beta_sf2 = beta * p._sf2[:, :, None]  # (R, O, N)

    def _prior(self, z: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """Prior draw at standardised inputs ``z`` (B, O, Q, D) -> (B, O, Q)."""
        arg = np.einsum("boqd,bofd->boqf", z, self._omega[idx]) + self._phase[idx][:, :, None, :]
        return np.einsum("boqf,bof->boq", np.cos(arg), self._w[idx])

    def mean(self, u: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """The sampled (v, omega) at queries ``u`` ``(B, D)`` or ``(B, Q, D)`` (see
        :meth:`FastGPPredictor.mean`) of robots ``idx``."""
        p = self.predictor
        idx = np.asarray(idx, dtype=int)
        u = np.asarray(u, dtype=float)
        u3 = u[:, None, :] if u.ndim == 2 else u
        z = (u3 - p._xm[idx][:, None, :]) / p._xs[idx][:, None, :]  # (B, Q, D)
        zb = np.broadcast_to(z[:, None], (len(idx), p._sf2.shape[1], *z.shape[1:]))
        k = p._kernel(u3, idx)  # (B, O, Q, N), unit output scale
        delta = self._prior(zb, idx) - np.einsum("boqn,bon->boq", k, self._beta_sf2[idx])  # (B, O, Q)
        out = p.mean(u3, idx) + np.swapaxes(delta, 1, 2) * p._ys[idx][:, None, :]
        return out[:, 0] if u.ndim == 2 else out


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
