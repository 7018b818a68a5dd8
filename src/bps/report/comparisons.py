"""Pairwise comparisons of methods on a task: the difference of their seeds' means at the
budget, with Welch's t and a permutation test, for both of the paper's metrics.

Only finished runs count, and only runs measured alike (`measured`) are compared. The default
method comes first in each pair, so a positive difference means it is ahead.
"""

from __future__ import annotations

from collections import defaultdict
from itertools import combinations
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bps.report.curves import RunData
from bps.report.stats import permutation_p, welch_p

DEFAULT = "abs"
METRICS = {"best_objective": "best discounted", "best_return": "best return"}


class Comparison(NamedTuple):
    task: str
    measured: str
    metric: str
    first: str
    second: str
    first_values: tuple[float, ...]
    second_values: tuple[float, ...]

    @property
    def difference(self) -> float:
        return float(np.mean(self.first_values) - np.mean(self.second_values))

    @property
    def welch(self) -> tuple[float, float]:
        return welch_p(self.first_values, self.second_values)

    @property
    def permutation(self) -> float:
        return permutation_p(self.first_values, self.second_values)


def _order(method: str) -> tuple[bool, str]:
    return method != DEFAULT, method


def comparisons(runs: list[RunData]) -> list[Comparison]:
    """Every pair of methods with at least two finished seeds each on a task, per metric."""
    finished: dict[tuple[str, str], dict[str, list[RunData]]] = defaultdict(
        lambda: defaultdict(list))
    for r in runs:
        if r.finished and r.rows:
            finished[(r.task, r.measured)][r.method].append(r)
    out = []
    for (task, measured), by_method in sorted(finished.items()):
        methods = sorted((m for m, group in by_method.items() if len(group) >= 2), key=_order)
        for first, second in combinations(methods, 2):
            for metric in METRICS:
                values = [tuple(float(r.rows[-1][metric]) for r in sorted(
                    by_method[m], key=lambda r: r.seed)) for m in (first, second)]
                out.append(Comparison(task, measured, metric, first, second, *values))
    return out


def write_comparisons(runs: list[RunData], path: Path) -> Path | None:
    """comparisons.md: one line per task, metric and pair of methods; None if no pair has
    two finished seeds each."""
    found = comparisons(runs)
    if not found:
        return None
    lines = ["| task | measured | metric | A | B | seeds A, B | mean A | mean B | A − B | "
             "Welch t | Welch p | permutation p |", "|" + "---|" * 12]
    for c in found:
        digits = 3 if c.metric == "best_objective" else 1
        t, p = c.welch
        lines.append(
            f"| {c.task} | {c.measured} | {METRICS[c.metric]} | {c.first} | {c.second} | "
            f"{len(c.first_values)}, {len(c.second_values)} | "
            f"{np.mean(c.first_values):.{digits}f} | {np.mean(c.second_values):.{digits}f} | "
            f"{c.difference:+.{digits}f} | {t:+.2f} | {p:.3f} | {c.permutation:.3f} |")
    path.write_text(
        "Each pair at the budget, finished runs only (the default first: a positive A − B means "
        "it is ahead). Welch's t is two-sided; the permutation test relabels the pooled seeds "
        "(exact for these seed counts). Where every seed of both reached the same value, t is "
        "undefined (nan).\n\n" + "\n".join(lines) + "\n")
    return path
