"""The ARD RBF kernel with √d-scaled lengthscales (ALGORITHM §3) and its derivatives.

k(x, z) = σ_f² exp(−½ Σ_j (x_j − z_j)² / (ℓ_j² d)). Arrays are float64 numpy. Every kernel
value in BPS comes from `rbf_from_squared_distance`: through `rbf` (the GP), `rbf_scaled` (the
fits' batch of restarts) or directly (the acquisitions' differences to each candidate).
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
    return rbf_scaled((X1 - shift) * w, (X2 - shift) * w, outputscale**2)


def rbf_scaled(A: np.ndarray, B: np.ndarray, variance: float | np.ndarray) -> np.ndarray:
    """K between points already scaled by Λ^½ (and shifted alike): `A` (`... x n x d`) and `B`
    (`... x m x d`) give `... x n x m`, by the expansion ‖a‖² + ‖b‖² − 2aᵀb, batched over the
    leading axes (GP fits, one per restart); `variance` is σ_f², broadcast against the result."""
    sq = (A * A).sum(-1)[..., :, None] + (B * B).sum(-1)[..., None, :] \
        - 2.0 * A @ np.swapaxes(B, -1, -2)
    return rbf_from_squared_distance(sq, variance)


def rbf_from_squared_distance(r2: np.ndarray, variance: float | np.ndarray) -> np.ndarray:
    """k = σ_f² exp(−½ r²) from the squared distances `r2` of points scaled by Λ^½ (any shape;
    a negative r² from rounding counts as 0). `variance` is σ_f² as the caller squared it: a
    Python float's `**2` and an array's round differently in the last bit."""
    return variance * np.exp(-0.5 * np.maximum(r2, 0.0))


def rbf_grad_first(x: np.ndarray, X: np.ndarray, k_xX: np.ndarray,
                   lengthscale: np.ndarray) -> np.ndarray:
    """∂k(x, X_i)/∂x as a `d x n` matrix, given `k_xX` = k(x, X) (shape `n`)."""
    return -(x[:, None] - X.T) * inverse_squared_lengthscales(lengthscale)[:, None] * k_xX[None, :]


def rbf_grad_prior(lengthscale: np.ndarray, outputscale: float) -> np.ndarray:
    """Cov(∇f(x)) under the prior: σ_f² diag(1/(ℓ_j² d)), a `d x d` matrix."""
    return np.diag(outputscale**2 * inverse_squared_lengthscales(lengthscale))
