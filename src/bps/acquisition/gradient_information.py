"""Acquisitions that value a candidate z by what y_z would tell about ∇J(θ) (ALGORITHM §4).

Both need, for the center θ, c = Cov(∇f(θ), y_z | X) = ∂k(θ,z)/∂θ − ∂K(θ) K⁻¹ k(X,z) and
s² = Var(y_z | X) = σ_f² + σ_n² − k(X,z)ᵀK⁻¹k(X,z). Each acquisition is a function a(c, s²);
its gradient in z follows by the chain rule through c and s² (no autograd: this runs
32 × ~50 times per query, so numpy with analytic gradients keeps it in milliseconds).
"""

from __future__ import annotations

from abc import ABC, abstractmethod

import numpy as np

from bps.gp.cholesky import cholesky, solve
from bps.gp.kernel import inverse_squared_lengthscales, rbf_from_squared_distance
from bps.gp.model import GradientGP


class GradientInformation(ABC):
    """Caches everything about θ so that a candidate costs O(n d + n² + d²)."""

    def __init__(self, gp: GradientGP, theta: np.ndarray) -> None:
        self.gp, self.theta = gp, theta
        self.posterior = gp.gradient_posterior(theta)
        self.B = solve(gp.L, gp.grad_cross(theta).T)  # n x d: K⁻¹ ∂K(θ)ᵀ
        self.lam = inverse_squared_lengthscales(gp.hypers.lengthscale)
        self.prior_var = gp.hypers.outputscale**2 + gp.hypers.noise**2

    def covariance(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """c (`q x d`) and s² (`q`) for candidates `Z` (`q x d`)."""
        c, s2, *_ = self._covariance(Z)
        return c, s2

    def _covariance(self, Z: np.ndarray) -> tuple[np.ndarray, ...]:
        """c, s², and on the way k(X, z) (`q x n`), K⁻¹k(X, z) and k(θ, z) (`q`).

        Each candidate gets exactly the arithmetic it would get alone (`np.matmul` on stacks
        of vectors runs BLAS dot and gemv per candidate, and K⁻¹k is one solve per candidate:
        OpenBLAS's solve with many right-hand sides rounds differently on some CPUs, and under
        load it is also slower), so a batch changes no bits.
        """
        h, w = self.gp.hypers, np.sqrt(self.lam)
        D = (self.gp.X[None, :, :] - Z[:, None, :]) * w  # scaled differences, q x n x d
        k = rbf_from_squared_distance((D * D).sum(-1), h.outputscale**2)
        K_inv_k = np.stack([solve(self.gp.L, row[:, None])[:, 0] for row in k])
        delta = self.theta - Z
        E = delta * w
        kappa = rbf_from_squared_distance((E * E).sum(-1), h.outputscale**2)
        c = -kappa[:, None] * self.lam * delta - _matvec(self.B.T, k)  # ∂k(θ,z)/∂θ − Bᵀk
        s2 = self.prior_var - _dot(k, K_inv_k)
        return c, s2, k, K_inv_k, kappa

    def __call__(self, Z: np.ndarray) -> np.ndarray:
        """Acquisition values of candidates `Z` (`q x d`), shape `q`."""
        return self.values_and_partials(*self.covariance(Z))[0]

    def value_and_grad(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """a(z) and ∂a/∂z for one candidate `z` (`d`)."""
        values, grads = self.values_and_grads(z[None, :])
        return float(values[0]), grads[0]

    def values_and_grads(self, Z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """a(z) (`q`) and ∂a/∂z (`q x d`) for candidates `Z` (`q x d`)."""
        c, s2, k, K_inv_k, kappa = self._covariance(Z)
        values, g_c, g_s = self.values_and_partials(c, s2)
        delta, lam = self.theta - Z, self.lam
        lam_g = lam * g_c
        d_dk = kappa[:, None] * (lam_g - lam * delta * _dot(delta, lam_g)[:, None])  # (∂dk/∂z)ᵀg_c
        y = -_matvec(self.B, g_c) - (2.0 * g_s)[:, None] * K_inv_k  # ∂a/∂k(X, z)
        yk = y * k  # (∂k(X, z)/∂z)ᵀ y = −Λ (Σᵢ yᵢkᵢ z − Xᵀ(y ⊙ k))
        return values, d_dk - lam * (yk.sum(1)[:, None] * Z - _matvec(self.gp.X.T, yk))

    @abstractmethod
    def values_and_partials(self, c: np.ndarray,
                            s2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """a(c, s²) (`q`), ∂a/∂c (`q x d`) and ∂a/∂s² (`q`) for `q` candidates."""


def _dot(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Row-wise aᵢ·bᵢ of `q x m` arrays, each by BLAS dot as `a @ b` would do it."""
    return np.matmul(A[:, None, :], B[:, :, None])[:, 0, 0]


def _libm_square(x: np.ndarray) -> np.ndarray:
    """x² by C's pow(), as scalar `x**2` computes it (an array's `x**2` is x·x, which differs in
    about 1 of 1000 last bits): runs made before candidates were batched stay reproducible."""
    return np.array([v**2 for v in x.tolist()])


def _matvec(M: np.ndarray, V: np.ndarray) -> np.ndarray:
    """M vᵢ for each row of `V`, each by BLAS gemv as `M @ v` would do it."""
    return np.matmul(M, V[:, :, None])[:, :, 0]


class MPDAcquisition(GradientInformation):
    """α(z) = E[μ′ᵀ Σ′⁻¹ μ′ after observing y_z] = μ′ᵀΣ′_z⁻¹μ′ + AᵀΣ′_z⁻¹A, A = c/s.

    With Σ′_z = Σ′ − ccᵀ/s², β = Σ′⁻¹μ′ and Sherman–Morrison:
    α = μ′ᵀβ + ((βᵀc)² + cᵀΣ′⁻¹c) / (s² − cᵀΣ′⁻¹c).
    """

    def __init__(self, gp: GradientGP, theta: np.ndarray) -> None:
        super().__init__(gp, theta)
        self.L_S = cholesky(self.posterior.covariance, "gradient covariance Σ′")
        self.beta = solve(self.L_S, self.posterior.mean)
        self.base = float(self.posterior.mean @ self.beta)

    def values_and_partials(self, c: np.ndarray,
                            s2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        G_c = solve(self.L_S, c.T).T
        a, q = _dot(c, np.broadcast_to(self.beta, c.shape)), _dot(c, G_c)
        den = s2 - q
        top = a * a + q
        den2 = _libm_square(den)
        g_c = (2 * a[:, None] * self.beta + 2 * G_c) / den[:, None] + (top / den2)[:, None] * 2 * G_c
        return self.base + top / den, g_c, -top / den2


class GIBOAcquisition(GradientInformation):
    """Gradient information: the reduction of tr Σ′(θ) from observing y_z, cᵀc/s²."""

    def values_and_partials(self, c: np.ndarray,
                            s2: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        cc = _dot(c, c)
        return cc / s2, 2 * c / s2[:, None], -cc / _libm_square(s2)
