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
    path.write_text("\n".join(md) + "\n")
    return path
