"""An independent re-derivation of the gradient posterior from ALGORITHM §3, for method tests:
explicit kernel sums and dense inverses, none of the package's GP code."""

import math

import numpy as np

from bps.gp import GradientGP, Hyperparameters
from bps.gp.means import ConstantMean

# five points around 0 in d = 2 on the plane y = 3 x₀ − x₁, with a fitted-looking constant
X = np.array([[0.0, 0.0], [0.02, 0.0], [0.0, 0.02], [-0.02, 0.01], [0.01, -0.02]])
Y = 3 * X[:, 0] - X[:, 1]
HYPERS = Hyperparameters(np.array([0.03, 0.02]), 0.1, 1e-3, 0.05)


def small_gp():
    return GradientGP(X, Y, ConstantMean(), HYPERS)


def gradient_posterior(x, X=X, y=Y, h=HYPERS):
    """μ′(x) = ∂K K⁻¹(y − c) and Σ′(x) = σ_f² diag(1/(ℓ² d)) − ∂K K⁻¹ ∂Kᵀ, term by term."""
    n, d = X.shape
    inv_l2 = 1.0 / (h.lengthscale**2 * d)

    def k(a, b):
        return h.outputscale**2 * math.exp(-0.5 * sum((a[j] - b[j]) ** 2 * inv_l2[j] for j in range(d)))

    K = np.array([[k(X[i], X[m]) for m in range(n)] for i in range(n)]) + h.noise**2 * np.eye(n)
    dK = np.array([[-(x[j] - X[i, j]) * inv_l2[j] * k(x, X[i]) for i in range(n)]
                   for j in range(d)])
    K_inv = np.linalg.inv(K)
    mu = dK @ K_inv @ (y - h.constant)
    Sigma = h.outputscale**2 * np.diag(inv_l2) - dK @ K_inv @ dK.T
    return mu, Sigma


def ascent(x):
    """v* = Σ′⁻¹μ′ and P = Φ(√(μ′ᵀΣ′⁻¹μ′))."""
    mu, Sigma = gradient_posterior(x)
    v = np.linalg.inv(Sigma) @ mu
    return v, 0.5 * (1 + math.erf(math.sqrt(mu @ v) / math.sqrt(2)))
