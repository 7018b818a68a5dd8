"""Where the wall-clock goes: seconds per iteration by part, per method × task (`costs.md`).

Learning work is everything but the re-evaluations for the best-so-far metric (they are not
part of the method); its ratio to the simulation time of the learning episodes is the cost
ratio of BENCHMARKS.md. Iteration 0 (the initial design) is left out.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from bps.report.curves import RunData

PARTS = ("simulation", "critic_training", "critic_validation", "gp_fit", "acquisition", "step",
         "training", "other", "evaluation")


def iteration_costs(rows: list[dict]) -> dict[str, np.ndarray]:
    """Seconds per iteration (from iteration 1) of each part, and `ratio` = learning / simulation."""
    rows = [r for r in rows if r.get("iteration", 0) > 0]
    parts = {p: np.array([float(r.get(f"time/{p}", 0.0)) for r in rows]) for p in PARTS}
    learning = np.array([float(r.get("time/total", 0.0)) for r in rows]) - parts["evaluation"]
    parts["learning"] = learning
    parts["ratio"] = learning / np.maximum(parts["simulation"], 1e-9)
    return parts


def write_costs(runs: list[RunData], path: Path) -> Path | None:
    """The cost table (Markdown, at `path`): mean seconds per iteration over all iterations of
    all seeds, the median and the pooled (Σ learning / Σ simulation) ratio; None when no run has
    a timed iteration."""
    groups: dict[tuple[str, str], list[dict[str, np.ndarray]]] = defaultdict(list)
    for r in runs:
        costs = iteration_costs(r.rows)
        if len(costs["ratio"]):
            groups[(r.method, r.task)].append(costs)
    if not groups:
        return None
    heads = [*PARTS[:-1], "learning total", "learning / simulation: median", "pooled",
             "re-evaluation (not learning)"]
    md = ["Seconds per iteration (mean over iterations ≥ 1 and seeds). Learning is everything "
          "but the re-evaluations, simulation included, so its ratio to simulation is at least "
          "1×.", "",
          "| method | task | seeds | iterations | " + " | ".join(h.replace("_", " ") for h in heads)
          + " |", "|" + "---|" * (4 + len(heads))]
    for (method, task), group in sorted(groups.items()):
        cat = {k: np.concatenate([g[k] for g in group]) for k in group[0]}
        pooled = cat["learning"].sum() / max(cat["simulation"].sum(), 1e-9)
        cells = [f"{cat[p].mean():.2f}" for p in PARTS[:-1]]
        cells += [f"{cat['learning'].mean():.2f}", f"{np.median(cat['ratio']):.1f}×",
                  f"{pooled:.1f}×", f"{cat['evaluation'].mean():.2f}"]
        md.append(f"| {method} | {task} | {len(group)} | {len(cat['ratio'])} | "
                  + " | ".join(cells) + " |")
    md += ["", *reach_table(runs)]
    path.write_text("\n".join(md) + "\n")
    return path


REACH = (0.5, 0.75, 0.9)
"""Fractions of a task's best return at which `reach_table` reads each run's cost."""


def learning_hours(rows: list[dict], workers: int) -> np.ndarray:
    """Core-hours of learning (everything but the re-evaluations) up to each logged iteration:
    wall-clock hours times the run's worker processes (a run of 0 workers, one per core, counts
    as one: its core count is not recorded)."""
    seconds = np.array([float(r.get("time/total", 0.0)) - float(r.get("time/evaluation", 0.0))
                        for r in rows])
    return np.cumsum(seconds) * max(workers, 1) / 3600


def reach_table(runs: list[RunData]) -> list[str]:
    """Markdown lines: per task with a positive best return, the core-hours of learning and the
    learning episodes each method's seeds needed until their best so far first reached each
    fraction of the best return any finished run found on that task (median over the seeds
    that got there, and how many did)."""
    finished = [r for r in runs if r.finished and r.rows]
    best: dict[str, float] = {}
    for r in finished:
        best[r.task] = max(best.get(r.task, -np.inf), max(float(x["best_return"]) for x in r.rows))
    lines: list[str] = []
    for task in sorted(t for t, b in best.items() if b > 0):
        groups: dict[str, list[RunData]] = defaultdict(list)
        for r in finished:
            if r.task == task:
                groups[r.method].append(r)
        if not lines:
            lines += ["Core-hours of learning (re-evaluations left out) and learning episodes "
                      "until the best so far first reached a fraction of the best return any "
                      "finished run found on the task: the median over the seeds that got "
                      "there, with how many did.", "",
                      "| task | best return | method | seeds | "
                      + " | ".join(f"{f:.0%}: core-hours | episodes" for f in REACH) + " |",
                      "|" + "---|" * (4 + 2 * len(REACH))]
        for method, group in sorted(groups.items()):
            cells = []
            for f in REACH:
                hours, episodes = [], []
                for r in group:
                    returns = np.array([float(x["best_return"]) for x in r.rows])
                    reached = np.flatnonzero(returns >= f * best[task])
                    if len(reached):
                        hours.append(learning_hours(r.rows, r.workers)[reached[0]])
                        episodes.append(r.rows[reached[0]]["episodes"])
                n = f" ({len(hours)}/{len(group)})" if len(hours) < len(group) else ""
                cells += [f"{np.median(hours):.3f}{n}" if hours else f"– (0/{len(group)})",
                          f"{np.median(episodes):.0f}" if episodes else "–"]
            lines.append(f"| {task} | {best[task]:.1f} | {method} | {len(group)} | "
                         + " | ".join(cells) + " |")
    return lines
