"""Summary statistics shared by the report and the benchmark scripts."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np


def standard_error(values: Sequence[float] | np.ndarray) -> float:
    """The standard error of the mean, std(ddof=1)/√n; NaN for fewer than two values (one value
    has no spread to estimate, and 0 would claim an exact mean)."""
    x = np.asarray(values, dtype=float)
    return float(x.std(ddof=1) / np.sqrt(len(x))) if len(x) > 1 else float("nan")


def mean_and_error(values: Sequence[float] | np.ndarray, digits: int = 3,
                   signed: bool = False) -> str:
    """"mean ± SE" with `digits` decimals (a leading sign if `signed`); the mean alone for one
    value, "–" for none: a single seed has no spread to show."""
    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return "–"
    mean = f"{x.mean():{'+' if signed else ''}.{digits}f}"
    return f"{mean} ± {standard_error(x):.{digits}f}" if len(x) > 1 else mean
