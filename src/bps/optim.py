"""Multi-start box-constrained L-BFGS-B (SciPy): one run per start, keep the best.

Used for both the GP's marginal likelihood and the acquisition. Objectives return their
value and analytic gradient in numpy; a start whose objective fails numerically is dropped.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

from bps.errors import NumericalError

Objective = Callable[[np.ndarray], tuple[float, np.ndarray]]


class MultistartResult(NamedTuple):
    """`x` (`p`) and `value` of the best start; `values` (`r`) of every start (inf: failed)."""

    x: np.ndarray
    value: float
    values: np.ndarray


def minimize_multistart(f: Objective, starts: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                        max_iter: int = 200, ftol: float | None = None) -> MultistartResult:
    """Minimize `f` from each row of `starts` (`r x p`) within [lower, upper].

    `ftol` is L-BFGS-B's relative tolerance on f (SciPy's default ≈ 2.2e-9 when None).

    BLAS runs single-threaded here: at these sizes (n ≤ 75, d ≤ 216) threads cost up to 30×
    (measured in BENCHMARKS.md).
    """
    with threadpool_limits(limits=1, user_api="blas"):
        return _minimize_each(f, starts, lower, upper, max_iter, ftol)


def _minimize_each(f: Objective, starts: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                   max_iter: int, ftol: float | None) -> MultistartResult:
    bounds = list(zip(lower, upper, strict=True))
    options: dict[str, float] = {"maxiter": max_iter}
    if ftol is not None:
        options["ftol"] = ftol
    best_x, values = None, np.full(len(starts), np.inf)
    for i, x0 in enumerate(np.clip(starts, lower, upper)):
        try:
            result = minimize(f, x0, jac=True, method="L-BFGS-B", bounds=bounds,
                              options=options)
        except NumericalError:
            continue
        if np.isfinite(result.fun):
            values[i] = result.fun
            if best_x is None or result.fun <= values[np.isfinite(values)].min():
                best_x = result.x
    if best_x is None:
        raise NumericalError(f"All {len(starts)} starts of L-BFGS-B failed numerically.")
    return MultistartResult(np.asarray(best_x), float(values.min()), values)
