"""The paper's other figures from run folders: the Fig. 4 ablation and the Fig. 2 R² panels."""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import numpy as np

from bps.methods.registry import METHODS, MethodSpec
from bps.report.curves import RunData, band, plot_learning_curves, save_figure, step_curve


def _spec(method: str) -> MethodSpec | None:
    """The registry entry of a run's method; None for a name this version does not register
    (a folder written by another version): such a run has no traits."""
    return METHODS.get(method)


def ablation_arm_of(method: str) -> str | None:
    spec = _spec(method)
    return None if spec is None else spec.ablation_of


def plot_ablation(runs: list[RunData], out: Path) -> Path | None:
    """Fig. 4: the ablation arms, beside the method they ablate (the paper's ABS,
    `abs-paper`) and BPS's default `abs`, on the tasks where arms ran (discounted
    best-so-far)."""
    shown = ({ablation_arm_of(r.method) for r in runs} - {None}) | {"abs"}
    arms = [r for r in runs if ablation_arm_of(r.method) is not None or r.method in shown]
    tasks_with_arms = {r.task for r in arms if ablation_arm_of(r.method) is not None}
    arms = [r for r in arms if r.task in tasks_with_arms]
    if not arms:
        return None
    return plot_learning_curves(arms, out, (("best_objective", "best discounted scaled return"),))


def plot_r_squared(runs: list[RunData], out: Path) -> Path | None:
    """Fig. 2 and its appendix histograms: validation R² (aggregated mean on the window) and
    test R² (on fresh re-evaluations of the queries) over episodes, and their distributions.
    Where the weights were fitted on the window (stacked), also its held-out validation R²;
    where logged, the best single critic's R², which is what the paper's Fig. 2 plots."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    keys = (("critics/r2_aggregate", "validation R²"), ("critics/test_r2", "test R²"))
    optional = (("critics/r2_aggregate_held_out", "validation R², held out"),
                ("critics/r2_best", "best critic's R² (the paper's validation R²)"))
    by_panel: dict[tuple[str, str], list[RunData]] = defaultdict(list)  # (task, method)
    for r in runs:
        if any(keys[0][0] in x for x in r.rows):
            by_panel[(r.task, r.method)].append(r)
    if not by_panel:
        return None
    panels = sorted(by_panel)
    fig, axes = plt.subplots(2, len(panels), figsize=(4.5 * len(panels), 6.4), squeeze=False)
    for j, (task, method) in enumerate(panels):
        group = by_panel[(task, method)]
        budget = max(r.budget for r in group)
        grid = np.linspace(0, budget, 100)
        shown = (*keys, *(o for o in optional if any(o[0] in x for r in group for x in r.rows)))
        for key, label in shown:
            rows = [[x for x in r.rows if np.isfinite(x.get(key, np.nan))] for r in group]
            curves = np.stack([step_curve(rs, key, grid) for rs in rows if rs])
            mean, sem = band(np.clip(curves, -1.0, 1.0))
            (line,) = axes[0][j].plot(grid, mean, label=label)
            axes[0][j].fill_between(grid, mean - sem, mean + sem, color=line.get_color(), alpha=0.25)
            values = np.clip([x[key] for rs in rows for x in rs], -1.0, 1.0)
            axes[1][j].hist(values, bins=30, range=(-1, 1), alpha=0.5,
                            label=f"{label} (median {np.median(values):.2f})")
        axes[0][j].set(title=f"{task}, {method} ({len(group)} runs)", xlabel="learning episodes",
                       ylabel="R² (clipped to [−1, 1])", ylim=(-1.05, 1.05))
        axes[1][j].set(xlabel="R² (clipped to [−1, 1])", ylabel="iterations")
        for ax in axes[:, j]:
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
    return save_figure(fig, out)
