"""A short account of one run folder (`bps show`): what ran, how far, how well, where the time went."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from bps.run import files
from bps.run.records import (
    check_files,
    is_finished,
    read_config,
    read_metrics_checked,
)

TIME_PARTS = ("simulation", "evaluation", "gp_fit", "acquisition", "step", "critic_training",
              "critic_validation", "training", "other")
"""The `time/...` keys of metrics.jsonl that add up to `time/total` (seconds)."""


def split_times(times: dict[str, float], metrics: dict[str, float]) -> dict[str, float]:
    """Wall-clock split of an iteration: simulation / GP fit / acquisition / ... / other, from
    the runner's `times` (loop, evaluation, simulation) and the method's `time/...` metrics."""
    total = times.get("time/loop", 0.0) + times.get("time/evaluation", 0.0)
    parts = {"time/simulation": times.get("time/simulation", 0.0),
             "time/evaluation": times.get("time/evaluation", 0.0),
             **{k: float(v) for k, v in metrics.items() if k.startswith("time/")}}
    parts["time/other"] = max(total - sum(parts.values()), 0.0)
    parts["time/total"] = total
    return parts


class RunSummary(NamedTuple):
    folder: Path
    method: str
    task: str
    env_id: str
    seed: int
    budget: int
    episodes: int
    """Learning episodes played up to the last logged iteration."""
    eval_episodes: int
    iterations: int
    status: str
    """finished, stopped (can be resumed) or not started (no iteration logged)."""
    best_return: float | None
    best_objective: float | None
    center_return: float | None
    seconds: dict[str, float]
    """Wall-clock seconds per part, summed over iterations; `total` is their sum."""
    files: list[tuple[str, int]]
    """(name, size in bytes) of each file and folder (name/) in the run folder."""
    problems: list[str]


def summarize_run(folder: Path) -> RunSummary:
    """The account of `folder`; RunFileError if one of its files is a link, a FIFO or a device
    (nothing is read through it)."""
    check_files(folder)
    config = read_config(folder)
    metrics = read_metrics_checked(folder)
    rows = metrics.rows
    last = rows[-1] if rows else {}
    seconds = {p: sum(float(r.get(f"time/{p}", 0.0)) for r in rows) for p in TIME_PARTS}
    seconds = {p: s for p, s in seconds.items() if s > 0}
    seconds["total"] = sum(float(r.get("time/total", 0.0)) for r in rows)
    status = "finished" if is_finished(folder) else "stopped" if rows else "not started"
    held = sorted((p.name + "/" * (p.is_dir() and not p.is_symlink()), files.size_of(p))
                  for p in folder.iterdir()
                  if not p.name.startswith("."))  # .lock and temporary files say nothing

    def value(key: str) -> float | None:
        return float(last[key]) if key in last else None

    return RunSummary(folder, config.method, config.task, config.env.env_id, config.run.seed,
                      config.run.episodes, int(last.get("episodes", 0)),
                      int(last.get("eval_episodes", 0)), len(rows), status, value("best_return"),
                      value("best_objective"), value("center_return"), seconds, held,
                      metrics.problems)


def describe(s: RunSummary) -> list[str]:
    """The summary as the lines `bps show` prints."""
    lines = [f"{s.folder}: {s.method} on {s.task} ({s.env_id}), seed {s.seed}, {s.status}",
             f"  budget      {s.episodes} of {s.budget} learning episodes in {s.iterations} "
             f"iterations (+{s.eval_episodes} evaluation episodes)"]
    if s.best_return is not None:
        lines.append(f"  best        return {s.best_return:.1f}, discounted "
                     f"{s.best_objective:.4f}; last center {s.center_return:.1f}")
    total = s.seconds["total"]
    parts = ", ".join(f"{p.replace('_', ' ')} {v:.1f} s ({v / total:.0%})"
                      for p, v in s.seconds.items() if p != "total" and total > 0)
    lines.append(f"  time        {total:.1f} s" + (f": {parts}" if parts else ""))
    lines.append("  files       " + ", ".join(f"{name} ({_readable(size)})" for name, size in s.files))
    lines += [f"  problem     {problem}" for problem in s.problems]
    return lines


def _readable(size: int) -> str:
    for unit in ("B", "kB", "MB"):
        if size < 1000:
            return f"{size:.0f} {unit}"
        size //= 1000
    return f"{size:.0f} GB"
