"""Learning curves at the paper's budgets: a grid of (method, task, seed) runs.

    python benchmarks/learning_curves.py --methods mpd ars --tasks inverted-pendulum swimmer \
        --seeds 3 --parallel 2 --out benchmarks/out/curves

Runs go to OUT/METHOD-TASK-sSEED (finished runs are skipped, interrupted ones resumed), each
with one rollout worker; `--parallel` runs go side by side. Prints, per method and task, the
best undiscounted and discounted return at the budget (mean ± standard error over seeds) and
the mean wall-clock time per run; the curves go to OUT/curves.png.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

from bps.report.stats import mean_and_error


def run_one(method: str, task: str, seed: int, out: Path, extra: list[str]) -> Path:
    folder = out / f"{method}-{task}-s{seed}"
    if (folder / "final_policy.npz").exists():
        return folder
    resume = ["--resume"] if (folder / "checkpoint.zip").exists() else []
    cmd = [sys.executable, "-m", "bps.cli", "run", method, task, "--seed", str(seed), "--out",
           str(folder), "--workers", "1", "--no-progress", *resume, *extra]
    subprocess.run(cmd, check=True, capture_output=True)
    return folder


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--methods", nargs="+", default=["mpd", "ars"])
    p.add_argument("--tasks", nargs="+", default=["inverted-pendulum", "swimmer"])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--parallel", type=int, default=2)
    p.add_argument("--out", type=Path, default=Path("benchmarks/out/curves"))
    p.add_argument("extra", nargs="*", help="options passed to every `bps run` (after --)")
    args = p.parse_args()
    grid = [(m, t, s) for m in args.methods for t in args.tasks for s in range(args.seeds)]
    with ThreadPoolExecutor(args.parallel) as pool:
        folders = list(pool.map(lambda g: run_one(*g, args.out, args.extra), grid))
    print("| method | task | seeds | best return (undiscounted) | best discounted | minutes/run |")
    print("|---|---|---|---|---|---|")
    for method in args.methods:
        for task in args.tasks:
            rows = [[json.loads(line) for line in (f / "metrics.jsonl").read_text().splitlines()]
                    for f, (m, t, _) in zip(folders, grid, strict=True) if (m, t) == (method, task)]
            best = np.array([r[-1]["best_return"] for r in rows])
            obj = np.array([r[-1]["best_objective"] for r in rows])
            minutes = np.mean([r[-1]["time/elapsed"] for r in rows]) / 60
            print(f"| {method} | {task} | {len(rows)} | {mean_and_error(best, 1)} "
                  f"({', '.join(f'{b:.0f}' for b in best)}) | {mean_and_error(obj)} "
                  f"| {minutes:.1f} |")
    from bps.report.curves import find_runs, plot_learning_curves

    plot_learning_curves(find_runs([args.out]), args.out / "curves.png")


if __name__ == "__main__":
    main()
