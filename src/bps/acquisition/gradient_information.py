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
from bps.gp.kernel import inverse_squared_lengthscales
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
        k_XZ = self.gp.kernel(self.gp.X, Z)  # n x q
        kappa = self.gp.kernel(self.theta[None, :], Z)[0]  # q
        dk = -kappa[:, None] * (self.theta[None, :] - Z) * self.lam  # ∂k(θ, z)/∂θ, q x d
        c = dk - k_XZ.T @ self.B
        s2 = self.prior_var - (k_XZ * solve(self.gp.L, k_XZ)).sum(0)
        return c, s2

    def __call__(self, Z: np.ndarray) -> np.ndarray:
        """Acquisition values of candidates `Z` (`q x d`), shape `q`."""
        c, s2 = self.covariance(Z)
        return np.array([self.value_and_partials(ci, si)[0] for ci, si in zip(c, s2, strict=True)])

    def value_and_grad(self, z: np.ndarray) -> tuple[float, np.ndarray]:
        """a(z) and ∂a/∂z for one candidate `z` (`d`)."""
        X = self.gp.X
        k = self.gp.kernel(X, z[None, :])[:, 0]  # n
        K_inv_k = solve(self.gp.L, k)
        delta = self.theta - z
        kappa = self.gp.kernel(self.theta[None, :], z[None, :])[0, 0]
        c = -kappa * self.lam * delta - self.B.T @ k
        s2 = self.prior_var - k @ K_inv_k
        value, g_c, g_s = self.value_and_partials(c, s2)

        def J_k_T(y: np.ndarray) -> np.ndarray:  # (∂k(X, z)/∂z)ᵀ y
            yk = y * k
            return -self.lam * (yk.sum() * z - X.T @ yk)

        lam_g = self.lam * g_c
        d_dk = kappa * (lam_g - self.lam * delta * (delta @ lam_g))  # (∂dk/∂z)ᵀ g_c
        grad = d_dk + J_k_T(-(self.B @ g_c) - 2.0 * g_s * K_inv_k)
        return value, grad

    @abstractmethod
    def value_and_partials(self, c: np.ndarray, s2: float) -> tuple[float, np.ndarray, float]:
        """a(c, s²), ∂a/∂c (`d`) and ∂a/∂s² for one candidate."""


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

    def value_and_partials(self, c: np.ndarray, s2: float) -> tuple[float, np.ndarray, float]:
        G_c = solve(self.L_S, c)
        a, q = float(self.beta @ c), float(c @ G_c)
        den = s2 - q
        top = a * a + q
        g_c = (2 * a * self.beta + 2 * G_c) / den + top / den**2 * 2 * G_c
        return self.base + top / den, g_c, -top / den**2


class GIBOAcquisition(GradientInformation):
    """Gradient information: the reduction of tr Σ′(θ) from observing y_z, cᵀc/s²."""

    def value_and_partials(self, c: np.ndarray, s2: float) -> tuple[float, np.ndarray, float]:
        cc = float(c @ c)
        return cc / s2, 2 * c / s2, -cc / s2**2
