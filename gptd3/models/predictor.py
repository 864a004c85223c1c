"""The closed-form GP predictor the environments and the planner call millions of times, and posterior
function samples for the training variants.

:class:`FastGPPredictor` evaluates the posterior mean and variance of the fitted GPs (paper eq. 13) with
NumPy from precomputed ``alpha = (K + s^2 I)^-1 y`` and the Cholesky factor of ``K + s^2 I``, batched over
robots and query points; :class:`PosteriorSample` is one function drawn from the posterior on a grid, for
an episode of the ``posterior`` and ``randomised`` training dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from scipy.linalg import cho_solve, solve_triangular

from gptd3.models.gp import DTYPE, INPUTS, OUTPUTS, FittedGP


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
        return _prior(z, self._omega[idx], self._phase[idx], self._w[idx])

    def mean(self, u: np.ndarray, idx: np.ndarray) -> np.ndarray:
        """The sampled (v, omega) at queries ``u`` ``(B, D)`` or ``(B, Q, D)`` (see
        :meth:`FastGPPredictor.mean`) of robots ``idx``."""
        idx = np.asarray(idx, dtype=int)
        return _sample_mean(
            self.predictor, (self._omega[idx], self._phase[idx], self._w[idx], self._beta_sf2[idx]), u, idx
        )


class SampleRows:
    """The rows of a batch each from its own posterior sample and robot (the seeds of a seed batch, each in its
    episode's draw): :meth:`mean` computes for every row what ``samples[i].mean(u[i:i+1], idx[i:i+1])`` gives,
    with the same operations (the per-row arrays are gathered once), in one call.

    Args:
        samples: One :class:`PosteriorSample` per row, all of one predictor's fitted GPs.
        idx: ``(B,)`` each row's robot (predictor index).
    """

    def __init__(self, samples: Sequence[PosteriorSample], idx: np.ndarray) -> None:
        self.predictor = samples[0].predictor
        self.idx = np.asarray(idx, dtype=int)
        if len(samples) != len(self.idx):
            raise ValueError(f"SampleRows: {len(samples)} samples for {len(self.idx)} rows")
        rows = list(zip(samples, self.idx, strict=True))
        self._rows = tuple(
            np.stack([getattr(smp, name)[r] for smp, r in rows]) for name in ("_omega", "_phase", "_w", "_beta_sf2")
        )

    def mean(self, u: np.ndarray) -> np.ndarray:
        """``(B, D)`` queries, one per row -> ``(B, 2)`` sampled (v, omega)."""
        return _sample_mean(self.predictor, self._rows, u, self.idx)


def _prior(z: np.ndarray, omega: np.ndarray, phase: np.ndarray, w: np.ndarray) -> np.ndarray:
    """A prior draw ``sqrt(2 s_f^2 / F) sum_j w_j cos(omega_j . z + b_j)`` at ``z`` (B, O, Q, D), from each row's
    features ``omega`` (B, O, F, D), phases (B, O, F) and weights (B, O, F) -> (B, O, Q)."""
    arg = np.einsum("boqd,bofd->boqf", z, omega) + phase[:, :, None, :]
    return np.einsum("boqf,bof->boq", np.cos(arg), w)


def _sample_mean(p: FastGPPredictor, rows: tuple, u: np.ndarray, idx: np.ndarray) -> np.ndarray:
    """Pathwise-conditioned posterior samples (:class:`PosteriorSample`) at queries ``u`` of robots ``idx``, from
    each row's ``(omega, phase, w, beta_sf2)``."""
    omega, phase, w, beta = rows
    u = np.asarray(u, dtype=float)
    u3 = u[:, None, :] if u.ndim == 2 else u
    z = (u3 - p._xm[idx][:, None, :]) / p._xs[idx][:, None, :]  # (B, Q, D)
    zb = np.broadcast_to(z[:, None], (len(idx), p._sf2.shape[1], *z.shape[1:]))
    k = p._kernel(u3, idx)  # (B, O, Q, N), unit output scale
    delta = _prior(zb, omega, phase, w) - np.einsum("boqn,bon->boq", k, beta)  # (B, O, Q)
    out = p.mean(u3, idx) + np.swapaxes(delta, 1, 2) * p._ys[idx][:, None, :]
    return out[:, 0] if u.ndim == 2 else out
