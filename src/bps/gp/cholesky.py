"""Cholesky factorization with jitter retries that ends in a clear error, never a hang."""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy.linalg import lapack

from bps.errors import NumericalError

log = logging.getLogger(__name__)

JITTER, MAX_TRIES = 1e-10, 6
"""Relative jitter (times the mean diagonal) for float64, ×10 per retry, as in GPyTorch."""


def cholesky(A: np.ndarray, what: str = "matrix") -> np.ndarray:
    """Lower Cholesky factor of the s.p.d. `A` (`n x n`), adding jitter if it is only p.s.d."""
    if not math.isfinite(A.sum()):
        raise NumericalError(f"The {what} holds NaN or inf; check the returns and options.")
    jitter = 0.0
    for attempt in range(MAX_TRIES + 1):
        try:
            L = np.linalg.cholesky(A + jitter * np.eye(A.shape[0]) if jitter else A)
            if attempt:
                log.debug("%s needed jitter %.1e", what, jitter)
            return L
        except np.linalg.LinAlgError:
            jitter = (float(np.mean(np.diag(A))) or 1.0) * JITTER * 10.0**attempt
    raise NumericalError(
        f"The {what} ({A.shape[0]}x{A.shape[0]}) is not positive definite even with jitter "
        f"{jitter:.1e}. Usually the data hold duplicate points with a near-zero noise bound; "
        "raise bo.noise_floor or check the environment's returns.")


def solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A⁻¹B from the lower factor L of A (LAPACK potrs directly: these matrices are small and
    SciPy's wrappers cost more than the solve)."""
    x, info = lapack.dpotrs(L, B, lower=1)
    assert info == 0, info
    return x


def half_solve(L: np.ndarray, B: np.ndarray) -> np.ndarray:
    """L⁻¹B (so that (L⁻¹B)ᵀ(L⁻¹B) = BᵀA⁻¹B)."""
    x, info = lapack.dtrtrs(L, B, lower=1)
    assert info == 0, info
    return x
