"""The GP over returns J(θ) and its gradient posterior (ALGORITHM §3).

With K = K(X,X) + σ_n²I, residuals r = y − m(X) − c and α = K⁻¹r, at a point x:

    μ′(x) = ∇m(x) + ∂K α,      Σ′(x) = σ_f² diag(1/(ℓ² d)) − ∂K K⁻¹ ∂Kᵀ,

where ∂K = ∂k(x, X)/∂x is `d x n`. The mean function's gradient ∇m and the residuals (not y)
are what make ABS's advantage mean work; the GIBO/MPD code forgot both.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bps.gp.cholesky import cholesky, half_solve, solve
from bps.gp.fit import HyperparameterBounds, Hyperparameters, fit_hyperparameters
from bps.gp.kernel import rbf, rbf_grad_first, rbf_grad_prior
from bps.gp.means import MeanFunction
from bps.state import State, array, check_keys, instance


class GradientPosterior(NamedTuple):
    """μ′ (`d`) and Σ′ (`d x d`): the posterior of ∇J at a point."""

    mean: np.ndarray
    covariance: np.ndarray


class Ascent(NamedTuple):
    """Most probable ascent direction v* = Σ′⁻¹μ′ (`d`) and P = Φ(√(μ′ᵀΣ′⁻¹μ′))."""

    direction: np.ndarray
    probability: float


class FitOptions(NamedTuple):
    """How `GradientGP.fit` chooses the hyperparameters (ALGORITHM §3).

    `noise_std` is σ̂ (the center rollouts' noise) and `floor` the lower floor of σ̂ and s in
    the boxes; `restarts` random starts of L-BFGS-B plus `warm_start` (e.g. the previous fit's
    optimum) when given; `on_mean_average` reproduces the released ABS code (B1): the fit sees
    y − mean(m(X)) instead of y − m(X).
    """

    lengthscale_bounds: tuple[float, float]
    noise_std: float
    restarts: int = 32
    floor: float = 1e-4
    on_mean_average: bool = False
    warm_start: Hyperparameters | None = None


class GradientGP:
    """A GP conditioned on `X` (`n x d`) and `y` (`n`) with prior mean `mean` + c."""

    def __init__(self, X: np.ndarray, y: np.ndarray, mean: MeanFunction, hypers: Hyperparameters,
                 mean_values: np.ndarray | None = None) -> None:
        """`mean_values` = m(X) when already computed (an advantage mean is not cheap)."""
        self.X, self.y, self.mean, self.hypers = X, y, mean, hypers
        K = self.kernel(X, X) + hypers.noise**2 * np.eye(X.shape[0])
        self.L = cholesky(K, "GP covariance")
        self.residual = y - (mean(X) if mean_values is None else mean_values) - hypers.constant
        self.alpha = solve(self.L, self.residual)

    def state_dict(self) -> State:
        """The data, hyperparameters and factors; not the mean function, which the owner keeps."""
        return {"X": self.X, "y": self.y, "hypers": self.hypers, "L": self.L,
                "residual": self.residual, "alpha": self.alpha}

    @classmethod
    def from_state_dict(cls, state: State, mean: MeanFunction, dim: int) -> GradientGP:
        """The GP `state_dict` gave, with prior mean `mean`, on `dim` parameters (nothing is
        recomputed: the factors are the saved ones)."""
        s = check_keys(state, ("X", "y", "hypers", "L", "residual", "alpha"), "the GP")
        n = array(s["X"], (None, dim), "gp.X").shape[0]
        for name, shape in (("y", (n,)), ("L", (n, n)), ("residual", (n,)), ("alpha", (n,))):
            array(s[name], shape, f"gp.{name}")
        hypers = instance(s["hypers"], Hyperparameters, "gp.hypers")
        array(hypers.lengthscale, (dim,), "gp.hypers.lengthscale")
        gp = cls.__new__(cls)
        gp.X, gp.y, gp.mean, gp.hypers = s["X"], s["y"], mean, hypers
        gp.L, gp.residual, gp.alpha = s["L"], s["residual"], s["alpha"]
        return gp

    @classmethod
    def fit(cls, X: np.ndarray, y: np.ndarray, mean: MeanFunction, options: FitOptions,
            rng: np.random.Generator) -> GradientGP:
        """Fit the hyperparameters on y − m(X) in their data-dependent boxes, then condition."""
        m = mean(X)
        residual = y - (m.mean() if options.on_mean_average else m)
        bounds = HyperparameterBounds.from_data(options.lengthscale_bounds, float(residual.std()),
                                                options.noise_std, mean.learns_constant,
                                                options.floor)
        hypers = fit_hyperparameters(X, residual, bounds, options.restarts, rng,
                                     options.warm_start)
        return cls(X, y, mean, hypers, m)

    def kernel(self, A: np.ndarray, B: np.ndarray) -> np.ndarray:
        return rbf(A, B, self.hypers.lengthscale, self.hypers.outputscale)

    def predict(self, Z: np.ndarray, prior: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """Posterior mean and variance (noise-free) of J at `Z` (`q x d`), each of shape `q`;
        `prior`: the mean function's values at `Z` where the caller has them."""
        k_XZ = self.kernel(self.X, Z)
        v = half_solve(self.L, k_XZ)
        mean = (self.mean(Z) if prior is None else prior) + self.hypers.constant + k_XZ.T @ self.alpha
        return mean, self.hypers.outputscale**2 - (v * v).sum(0)

    def grad_cross(self, x: np.ndarray) -> np.ndarray:
        """∂K = ∂k(x, X)/∂x, `d x n`."""
        k_xX = self.kernel(x[None, :], self.X)[0]
        return rbf_grad_first(x, self.X, k_xX, self.hypers.lengthscale)

    def gradient_posterior(self, x: np.ndarray) -> GradientPosterior:
        dK = self.grad_cross(x)
        mu_grad = self.mean.gradient(x) + dK @ self.alpha
        V = half_solve(self.L, dK.T)
        Sigma_grad = rbf_grad_prior(self.hypers.lengthscale, self.hypers.outputscale) - V.T @ V
        return GradientPosterior(mu_grad, 0.5 * (Sigma_grad + Sigma_grad.T))

    def ascent(self, x: np.ndarray, posterior: GradientPosterior | None = None) -> Ascent:
        """v* and P at `x`, from its `posterior` when already computed."""
        post = self.gradient_posterior(x) if posterior is None else posterior
        v_star = solve(cholesky(post.covariance, "gradient covariance Σ′"), post.mean)
        z = math.sqrt(max(float(post.mean @ v_star), 0.0))
        return Ascent(v_star, 0.5 * (1.0 + math.erf(z / math.sqrt(2.0))))
