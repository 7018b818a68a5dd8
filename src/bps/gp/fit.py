"""Fitting the GP's hyperparameters: bounded marginal likelihood of the residuals y − m(X).

Boxes are recomputed before each fit (ALGORITHM §3): ℓ_j ∈ [a, b]; σ_n ∈ [σ̂/3, 3σ̂] with σ̂
the noise of center rollouts; σ_f ∈ [s/3, 3s] with s = std(y − m(X)); c ∈ [−1, 1] when the
mean function learns a constant. Parameters are optimized as [log ℓ, log σ_f, log σ_n, c].
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bps.errors import NumericalError
from bps.gp.cholesky import cholesky, solve
from bps.gp.kernel import inverse_squared_lengthscales, rbf_scaled
from bps.optim import minimize_multistart

FIT_FTOL = 1e-6
"""Relative tolerance on the NLL: reaches the same optima as SciPy's 2.2e-9 at ~30% less time
(BENCHMARKS.md)."""


class Hyperparameters(NamedTuple):
    """ℓ (`d`, before the √d scaling), σ_f, σ_n and the constant c."""

    lengthscale: np.ndarray
    outputscale: float
    noise: float
    constant: float

    def pack(self) -> np.ndarray:
        return np.concatenate([np.log(self.lengthscale),
                               [math.log(self.outputscale), math.log(self.noise), self.constant]])

    @classmethod
    def unpack(cls, p: np.ndarray) -> Hyperparameters:
        return cls(np.exp(p[:-3]), math.exp(p[-3]), math.exp(p[-2]), float(p[-1]))


class HyperparameterBounds(NamedTuple):
    lengthscale: tuple[float, float]
    outputscale: tuple[float, float]
    noise: tuple[float, float]
    constant: tuple[float, float]

    @classmethod
    def from_data(cls, lengthscale: tuple[float, float], residual_std: float, noise_std: float,
                  learns_constant: bool, floor: float) -> HyperparameterBounds:
        s, sn = max(residual_std, floor), max(noise_std, floor)
        return cls(lengthscale, (s / 3, 3 * s), (sn / 3, 3 * sn),
                   (-1.0, 1.0) if learns_constant else (0.0, 0.0))

    def packed(self, d: int) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper bounds of the packed parameters (`d + 3` each)."""
        lo = [math.log(self.lengthscale[0])] * d + [math.log(self.outputscale[0]),
                                                   math.log(self.noise[0]), self.constant[0]]
        hi = [math.log(self.lengthscale[1])] * d + [math.log(self.outputscale[1]),
                                                   math.log(self.noise[1]), self.constant[1]]
        return np.array(lo), np.array(hi)


def negative_log_likelihood(p: np.ndarray, X: np.ndarray,
                            residual: np.ndarray) -> tuple[float, np.ndarray]:
    """−log N(residual − c; 0, K) and its gradient in the packed parameters `p`."""
    values, grads = negative_log_likelihood_batch(p[None, :], X, residual)
    if np.isnan(values[0]):
        raise NumericalError("The GP training covariance is not positive definite even with "
                             "jitter; raise bo.noise_floor or check the returns.")
    return float(values[0]), grads[0]


def negative_log_likelihood_batch(P: np.ndarray, X: np.ndarray,
                                  residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The NLL and its gradient for each row of `P` (`q x (d + 3)`); NaN where K fails.

    With W = K⁻¹ − ααᵀ, ∂NLL/∂p = ½ tr(W ∂K/∂p); for the lengthscales this is
    (rowsum(M)·X² − Σ_a X ⊙ MX) Λ with M = W ⊙ K_f, which never forms n x n x d arrays.
    The q kernel matrices are built and factorized in one call each; the rest, per row.
    """
    n, d = X.shape
    X = X - X.mean(axis=0)  # callers pass the same X many times; centering is cheap
    hypers = [Hyperparameters.unpack(p) for p in P]
    lam = inverse_squared_lengthscales(np.exp(P[:, :d]))
    w = np.sqrt(lam)[:, None, :]
    A, B = X * w, X * w  # two arrays, as before batching: A @ A.T would take another BLAS path
    K_f = rbf_scaled(A, B, np.array([h.outputscale**2 for h in hypers])[:, None, None])
    K = K_f + np.array([h.noise**2 for h in hypers])[:, None, None] * np.eye(n)
    try:
        Ls: list[np.ndarray | None] = list(np.linalg.cholesky(K))
    except np.linalg.LinAlgError:  # some row needs jitter (or fails): factorize one by one
        Ls = [_cholesky_or_none(Ki) for Ki in K]
    values, grads = np.full(len(P), np.nan), np.zeros_like(P)
    eye, XX = np.eye(n), X * X
    for i, (h, L) in enumerate(zip(hypers, Ls, strict=True)):
        if L is None:
            continue
        r = residual - h.constant
        alpha = solve(L, r)
        values[i] = 0.5 * r @ alpha + np.log(np.diag(L)).sum() + 0.5 * n * math.log(2 * math.pi)
        W = solve(L, eye) - np.outer(alpha, alpha)
        M = W * K_f[i]
        grad_log_l = (M.sum(1) @ XX - (X * (M @ X)).sum(0)) * lam[i]
        grads[i] = np.concatenate([grad_log_l, [M.sum(), h.noise**2 * np.trace(W), -alpha.sum()]])
    return values, grads


def _cholesky_or_none(K: np.ndarray) -> np.ndarray | None:
    try:
        return cholesky(K, "GP training covariance")
    except NumericalError:
        return None


def fit_hyperparameters(X: np.ndarray, residual: np.ndarray, bounds: HyperparameterBounds,
                        restarts: int, rng: np.random.Generator,
                        warm_start: Hyperparameters | None = None) -> Hyperparameters:
    """Maximize the marginal likelihood by L-BFGS-B from `restarts` random starts; keep the best.

    Starts are uniform in the (log-scaled) box; `warm_start` (e.g. the previous fit's optimum)
    is one more start, moved into the box.
    """
    d = X.shape[1]
    lo, hi = bounds.packed(d)
    starts = lo + rng.random((restarts, d + 3)) * (hi - lo)
    if warm_start is not None and warm_start.lengthscale.shape == (d,):
        starts = np.vstack([np.clip(warm_start.pack(), lo, hi), starts])
    result = minimize_multistart(lambda P: negative_log_likelihood_batch(P, X, residual), starts,
                                 lo, hi, ftol=FIT_FTOL)
    return Hyperparameters.unpack(result.x)
