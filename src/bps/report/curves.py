"""Learning curves from run folders: mean ± 68% band over seeds, against learning episodes,
environment steps or wall-clock seconds (`AXES`)."""

from __future__ import annotations

import logging
import warnings
from collections import defaultdict
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np

from bps.errors import BPSError, CheckpointError
from bps.run.records import (
    CONFIG_FILE,
    check_files,
    is_finished,
    read_config,
    read_metrics_checked,
)

log = logging.getLogger(__name__)


class RunData(NamedTuple):
    folder: Path
    method: str
    task: str
    seed: int
    budget: int
    rows: list[dict[str, Any]]
    finished: bool = False
    """The run reached its budget (it wrote its final policy)."""
    problems: tuple[str, ...] = ()
    """Lines of metrics.jsonl that could not be read (skipped)."""
    measured: str = "screened"
    """Which candidates its best-so-far curve measured (`run.eval_candidates`)."""
    workers: int = 1
    """Processes that played its episodes (`run.workers`; 0: one per core of its machine)."""

    @property
    def logged_until(self) -> float:
        """Episodes up to which the curve is known: the budget once the run finished (its last
        iteration may end a few episodes short), else its last logged episode count."""
        if not self.rows:
            return 0.0
        return float(self.budget) if self.finished else float(self.rows[-1]["episodes"])


def find_runs(paths: list[Path]) -> list[RunData]:
    """Run folders among `paths` and their subfolders (any depth). A config.json that is not a
    BPS run's is skipped; unreadable metrics lines are skipped too and named in `problems`."""
    runs, _ = find_runs_checked(paths)
    return runs


def find_runs_checked(paths: list[Path]) -> tuple[list[RunData], list[str]]:
    """`find_runs`, with the problems met on the way: foreign folders and unreadable lines."""
    folders: list[Path] = []
    for path in paths:
        if not path.exists():
            raise BPSError(f"{path} does not exist. Pass run folders written by `bps run` "
                           "(or folders that contain them).")
        folders += sorted({p.parent for p in path.rglob(CONFIG_FILE)})
    runs, problems = [], []
    for folder in folders:
        check_files(folder)  # a link or a FIFO: refused, not skipped
        try:
            config = read_config(folder)
        except CheckpointError as e:
            problems.append(f"{folder}: not a BPS run folder, skipped ({e})")
            log.warning(problems[-1])
            continue
        metrics = read_metrics_checked(folder)
        for problem in metrics.problems:
            log.warning(problem)
        problems += metrics.problems
        runs.append(RunData(folder, config.label, config.task, config.run.seed,
                            config.run.episodes, metrics.rows, is_finished(folder),
                            tuple(metrics.problems), config.run.eval_candidates,
                            config.run.workers))
    return runs, problems


class Axis(NamedTuple):
    """What a curve is drawn against: a cumulative metrics key, its label, and its scale."""

    key: str
    label: str
    log: bool


AXES = {"episodes": Axis("episodes", "learning episodes", False),
        "env_steps": Axis("env_steps", "environment steps (learning episodes)", True),
        "seconds": Axis("time/elapsed", "wall-clock seconds (the machine that ran it)", True)}
"""The x-axes of the curves. Steps and seconds are logarithmic: methods differ by orders of
magnitude in both."""


def has_axis(run: RunData, axis: str) -> bool:
    """Every record of `run` logged the axis (`env_steps` is written since 0.2.0)."""
    return bool(run.rows) and all(AXES[axis].key in r for r in run.rows)


def step_curve(rows: list[dict[str, Any]], key: str, grid: np.ndarray,
               until: float = float("inf"), x: str = "episodes") -> np.ndarray:
    """The last logged value of `key` at or before each value of `grid` on the cumulative
    axis `x` (a metrics key); NaN before the first record and after `until` (where a partial
    run knows nothing)."""
    at = np.array([r[x] for r in rows], dtype=float)
    values = np.array([r[key] for r in rows], dtype=float)
    index = np.searchsorted(at, grid, side="right") - 1
    return np.where((index >= 0) & (grid <= until), values[np.clip(index, 0, None)], np.nan)


def band(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard error over seeds (rows): the 68% band of a normal mean."""
    with np.errstate(invalid="ignore"), warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # grid points before a run's first record
        mean = np.nanmean(curves, axis=0)
        n = np.sum(np.isfinite(curves), axis=0)
        sem = np.nanstd(curves, axis=0, ddof=1) / np.sqrt(np.maximum(n, 1)) if len(curves) > 1 \
            else np.zeros_like(mean)
    return mean, np.nan_to_num(sem)


METRICS = (("best_objective", "best discounted scaled return"),
           ("best_return", "best undiscounted return"))


def _grid(group: list[RunData], axis: str) -> tuple[np.ndarray, list[float]]:
    """The points at which a task's curves are drawn, and how far each run's curve is known."""
    a = AXES[axis]
    if axis == "episodes":
        return np.linspace(0, max(r.budget for r in group), 200), [r.logged_until for r in group]
    ends = [float(r.rows[-1][a.key]) for r in group]
    first = min(float(r.rows[0][a.key]) for r in group)
    if a.log and first > 0:
        return np.geomspace(first, max(ends), 200), ends
    return np.linspace(0, max(ends), 200), ends


def plot_learning_curves(runs: list[RunData], out: Path,
                         metrics: tuple[tuple[str, str], ...] = METRICS,
                         axis: str = "episodes", columns: int | None = None) -> Path:
    """One panel per task and metric, one line per method (mean ± SEM over seeds), against
    `axis` (a key of AXES): each metric's tasks in rows of `columns` panels (default: one row),
    the metrics one below the other."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in runs if has_axis(r, axis)]
    if not runs:
        raise BPSError("No run with logged iterations to plot" + (
            "" if axis == "episodes" else f" against {axis} (its records lack "
            f"{AXES[axis].key!r}, written since BPS 0.2.0)") + "; check the folders.")
    by_task: dict[str, dict[str, list[RunData]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        by_task[r.task][r.method].append(r)
    tasks = sorted(by_task)
    colors = method_colors(runs)
    across = min(len(tasks), columns or len(tasks))
    down = -(-len(tasks) // across)  # rows of panels per metric
    fig, axes = plt.subplots(len(metrics) * down, across,
                             figsize=(4.5 * across, 3.4 * len(metrics) * down), squeeze=False)
    for i in range(len(metrics)):  # the empty places after each metric's last task
        for k in range(len(tasks), down * across):
            axes[i * down + k // across][k % across].set_visible(False)
    for j, task in enumerate(tasks):
        grid, _ = _grid([r for m in by_task[task].values() for r in m], axis)
        for i, (key, label) in enumerate(metrics):
            ax = axes[i * down + j // across][j % across]
            for method, group in sorted(by_task[task].items()):
                _, until = _grid(group, axis)
                curves = np.stack([step_curve(r.rows, key, grid, end, AXES[axis].key)
                                   for r, end in zip(group, until, strict=True)])
                mean, sem = band(curves)
                ax.plot(grid, mean, color=colors[method], label=f"{method} ({len(group)} seeds)")
                ax.fill_between(grid, mean - sem, mean + sem, color=colors[method], alpha=0.25)
            ax.set_xlabel(AXES[axis].label)
            if AXES[axis].log:
                ax.set_xscale("log")
            ax.set_ylabel(label)
            ax.set_title(task)
            ax.grid(alpha=0.3)
            ax.legend(fontsize=8)
    return save_figure(fig, out)


def method_colors(runs: list[RunData]) -> dict[str, str]:
    """One matplotlib color per method, the same in every panel of a figure."""
    return {m: f"C{i % 10}" for i, m in enumerate(sorted({r.method for r in runs}))}


def save_figure(fig: Any, out: Path) -> Path:
    """Lay out, write as PNG and close a matplotlib figure."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    try:  # an unwritable path is an OSError, which the CLI words as one paragraph
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=110)
    finally:
        plt.close(fig)
    return out
