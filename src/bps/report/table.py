"""The results table: best return at the budget and at fractions of it, per method × task.

When the methods of a task ran different budgets (a cut run), every row also gives the best
return at the task's shared budget (the smallest of them), so that rows compare on the same
episode axis.
"""

from __future__ import annotations

import csv
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np

from bps.report.curves import RunData, step_curve
from bps.report.stats import standard_error

FRACTIONS = (0.25, 0.5, 1.0)
PAPER = {("mpd", "inverted-pendulum"): 1000.0, ("abs", "inverted-pendulum"): 957.8,
         ("ars", "inverted-pendulum"): 935.8}
"""The paper's only exact numbers (ALGORITHM.md §9): undiscounted best at ~1,000 episodes, 5-seed
means on InvertedPendulum."""


class Cell(NamedTuple):
    mean: float
    sem: float
    n: int

    def text(self, digits: int, seeds: int) -> str:
        """mean ± SE (the mean alone for one seed), with the number of seeds behind it when
        fewer than `seeds` got there."""
        if self.n == 0:
            return "–"
        spread = f" ± {self.sem:.{digits}f}" if self.n > 1 else ""
        return f"{self.mean:.{digits}f}{spread}" + (f" (n={self.n})" if self.n < seeds else "")


def summarize(values: list[float]) -> Cell:
    v = np.array([x for x in values if np.isfinite(x)])
    if len(v) == 0:
        return Cell(float("nan"), float("nan"), 0)
    return Cell(float(v.mean()), standard_error(v), len(v))


class Row(NamedTuple):
    method: str
    task: str
    budget: int
    seeds: int
    partial: int
    undiscounted: list[Cell]
    discounted: list[Cell]
    center: Cell
    paper: float | None
    shared_budget: int
    shared: Cell
    """Best return (undiscounted) at `shared_budget`, the smallest budget of the task's methods."""
    measured: str = "screened"
    """Which candidates the best-so-far curve measured (`--eval-candidates`)."""


def centers_only(run: RunData) -> RunData:
    """The centers-only measurement of a run that measured more: the best so far over its
    iterations' centers, each on its fresh episodes. A center's fresh episodes have the same
    seeds under every schedule, so this is exactly what `--eval-candidates centers` records."""
    if run.measured == "centers":
        return run
    rows, best = [], (-np.inf, -np.inf)
    for r in run.rows:
        best = (max(best[0], r["center_return"]), max(best[1], r["center_objective"]))
        rows.append({**r, "best_return": best[0], "best_objective": best[1]})
    return run._replace(rows=rows, measured="centers")


def with_centers_only(runs: list[RunData]) -> list[RunData]:
    """`runs`, and the centers-only measurement of each that measured more (table rows of
    their own, so every task has the centers-only metric whatever its runs measured)."""
    return [*runs, *(centers_only(r) for r in runs if r.measured != "centers")]


def as_task_measures(run: RunData) -> RunData:
    """`run` under the measurement its task's preset names (the task table's `measure`), where
    it measured more: the one the task's curves are drawn with, so that no curve mixes seeds
    measured differently. Runs of other tasks, or measured alike or less, stay as they are."""
    from bps.presets import TASKS

    preset = TASKS.get(run.task)
    if preset is not None and preset.measure == "centers" and run.measured != "centers":
        return centers_only(run)
    return run


def at(run: RunData, key: str, episodes: float) -> float:
    """`key` at `episodes` (NaN where a partial run has not got to yet)."""
    return float(step_curve(run.rows, key, np.array([episodes]), run.logged_until)[0])


def build_rows(runs: list[RunData]) -> list[Row]:
    groups: dict[tuple[str, str, str], list[RunData]] = defaultdict(list)
    for r in runs:
        groups[(r.method, r.task, r.measured)].append(r)
    shared_budgets: dict[str, int] = {}
    for (_, task, _), group in groups.items():
        budget = max(r.budget for r in group)
        shared_budgets[task] = min(shared_budgets.get(task, budget), budget)
    rows = []
    for (method, task, measured), group in sorted(groups.items()):
        budget, shared_budget = max(r.budget for r in group), shared_budgets[task]
        logged = [r for r in group if r.rows]
        partial = sum(1 for r in logged if not r.finished)
        cells = {}
        for key in ("best_return", "best_objective"):
            cells[key] = [summarize([at(r, key, f * budget) for r in logged]) for f in FRACTIONS]
        center = summarize([r.rows[-1]["center_return"] for r in logged if r.finished])
        shared = summarize([at(r, "best_return", shared_budget) for r in logged])
        rows.append(Row(method, task, budget, len(logged), partial, cells["best_return"],
                        cells["best_objective"], center, PAPER.get((method, task)),
                        shared_budget, shared, measured))
    return rows


def write_table(rows: list[Row], md_path: Path, csv_path: Path) -> tuple[Path, Path]:
    """The Markdown and CSV tables, written to `md_path` and `csv_path`; returns both."""
    md_path.parent.mkdir(parents=True, exist_ok=True)
    heads = [f"{f:.0%}" for f in FRACTIONS]
    cut = any(r.shared_budget != r.budget for r in rows)
    md = ["| method | task | measured | budget | seeds | best return " + " | ".join(heads)
          + " | best discounted " + " | ".join(heads) + " | final center return | paper |"
          + (" best return at the task's shared budget |" if cut else ""),
          "|" + "---|" * (7 + 2 * len(FRACTIONS) + cut) + ""]
    for r in rows:
        note = f" ({r.partial} partial)" if r.partial else ""
        md.append(f"| {r.method} | {r.task} | {r.measured} | {r.budget} | {r.seeds}{note} | "
                  + " | ".join(c.text(1, r.seeds) for c in r.undiscounted) + " | "
                  + " | ".join(c.text(3, r.seeds) for c in r.discounted)
                  + f" | {r.center.text(1, r.seeds)} | "
                  + (f"{r.paper:.1f}" if r.paper is not None else "–") + " |"
                  + (f" {r.shared.text(1, r.seeds)} @ {r.shared_budget} |" if cut else ""))
    md_path.write_text("\n".join(md) + "\n")
    with csv_path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "task", "measured", "budget", "seeds", "partial", "metric",
                    "fraction", "mean", "sem", "n", "paper"])
        for r in rows:
            for metric, cells in (("best_return", r.undiscounted), ("best_objective", r.discounted)):
                for frac, c in zip(FRACTIONS, cells, strict=True):
                    paper = r.paper if metric == "best_return" and frac == 1.0 else None
                    w.writerow([r.method, r.task, r.measured, r.budget, r.seeds, r.partial,
                                metric, frac, c.mean, c.sem, c.n, "" if paper is None else paper])
            if r.shared_budget != r.budget:
                w.writerow([r.method, r.task, r.measured, r.budget, r.seeds, r.partial,
                            "best_return_shared",
                            r.shared_budget / r.budget, r.shared.mean, r.shared.sem, r.shared.n, ""])
    return md_path, csv_path


def write_seeds(runs: list[RunData], path: Path) -> Path:
    """Every run's own values behind the table: best return and best discounted objective at
    each fraction of its budget (NaN where a partial run has not got there)."""
    with path.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["method", "task", "measured", "seed", "budget", "finished", "episodes",
                    *(f"best_return_{frac:g}" for frac in FRACTIONS),
                    *(f"best_objective_{frac:g}" for frac in FRACTIONS)])
        for r in sorted(runs, key=lambda r: (r.task, r.method, r.measured, r.seed)):
            w.writerow([r.method, r.task, r.measured, r.seed, r.budget, int(r.finished),
                        r.rows[-1]["episodes"] if r.rows else 0,
                        *(at(r, key, frac * r.budget) if r.rows else float("nan")
                          for key in ("best_return", "best_objective") for frac in FRACTIONS)])
    return path
