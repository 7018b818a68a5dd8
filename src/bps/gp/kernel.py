"""The ARD RBF kernel with √d-scaled lengthscales (ALGORITHM §3) and its derivatives.

k(x, z) = σ_f² exp(−½ Σ_j (x_j − z_j)² / (ℓ_j² d)). Arrays are float64 numpy.
"""

from __future__ import annotations

import numpy as np


def inverse_squared_lengthscales(lengthscale: np.ndarray) -> np.ndarray:
    """Λ_jj = 1/(ℓ_j² d), shape `d`."""
    return 1.0 / (lengthscale**2 * lengthscale.shape[-1])


def rbf(X1: np.ndarray, X2: np.ndarray, lengthscale: np.ndarray,
        outputscale: float) -> np.ndarray:
    """K(X1, X2), shape `n x m`, for `X1` (`n x d`) and `X2` (`m x d`); `outputscale` is σ_f.

    Points are shifted by X2's mean before the expansion ‖a‖² + ‖b‖² − 2aᵀb, which keeps it
    accurate far from the origin.
    """
    w = np.sqrt(inverse_squared_lengthscales(lengthscale))
    shift = X2.mean(axis=0)
    A, B = (X1 - shift) * w, (X2 - shift) * w
    sq = (A * A).sum(-1)[:, None] + (B * B).sum(-1)[None, :] - 2.0 * A @ B.T
    return outputscale**2 * np.exp(-0.5 * np.maximum(sq, 0.0))


def rbf_grad_first(x: np.ndarray, X: np.ndarray, k_xX: np.ndarray,
                   lengthscale: np.ndarray) -> np.ndarray:
    """∂k(x, X_i)/∂x as a `d x n` matrix, given `k_xX` = k(x, X) (shape `n`)."""
    return -(x[:, None] - X.T) * inverse_squared_lengthscales(lengthscale)[:, None] * k_xX[None, :]


def rbf_grad_prior(lengthscale: np.ndarray, outputscale: float) -> np.ndarray:
    """Cov(∇f(x)) under the prior: σ_f² diag(1/(ℓ_j² d)), a `d x d` matrix."""
    return np.diag(outputscale**2 * inverse_squared_lengthscales(lengthscale))
