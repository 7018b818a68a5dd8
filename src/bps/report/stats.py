"""Summary statistics shared by the report and the benchmark scripts."""

from __future__ import annotations

import warnings
from collections.abc import Sequence

import numpy as np
from scipy import stats

PERMUTATIONS = 200_000
"""Relabellings of the permutation test (exact below this many splits of the pooled seeds)."""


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


def permutation_p(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> float:
    """Two-sided p of mean(a) − mean(b) under relabelling of the pooled seeds (exact up to
    PERMUTATIONS splits, else that many seeded random ones): twice the smaller one-sided share
    of relabellings at least as extreme. Unlike Welch's t it assumes nothing of the shape, which
    a bimodal task with 5–15 seeds does not give."""
    def difference(x: np.ndarray, y: np.ndarray, axis: int) -> np.ndarray:
        return np.mean(x, axis=axis) - np.mean(y, axis=axis)

    return float(stats.permutation_test((np.asarray(a, float), np.asarray(b, float)), difference,
                                        vectorized=True, n_resamples=PERMUTATIONS,
                                        alternative="two-sided",
                                        rng=np.random.default_rng(0)).pvalue)


def welch_p(a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """Welch's t of mean(a) − mean(b) and its two-sided p (seeds that all reached nearly one
    value, such as a solved task's, give SciPy's precision warning: the t stands as computed)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", "Precision loss", RuntimeWarning)
        result = stats.ttest_ind(np.asarray(a, float), np.asarray(b, float), equal_var=False)
    return float(result.statistic), float(result.pvalue)
