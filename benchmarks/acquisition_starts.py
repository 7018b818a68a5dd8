"""Acquisition: 32 random starts (the paper) against fewer starts, on the real GPs of a run.

    python benchmarks/acquisition_starts.py --method mpd --task hopper --episodes 150

Records every acquisition problem of a short run (the fitted GP and the center), then solves each
with each number of starts (the same random starts, nested) and reports the time per query and
the acquisition value reached, relative to the 32-start value (MPD's α is the expected
μ′ᵀΣ′⁻¹μ′ after the query; its increase over α(θ)'s base is what the query buys).
"""

from __future__ import annotations

import argparse
import pickle
import time
from pathlib import Path

import numpy as np

import bps.methods.local_bo as local_bo
from bps.acquisition.optimize import maximize_in_box
from bps.optim import Pruning
from recording import record_calls

# (name, starts, ftol, pruning): nested random starts, SciPy's default ftol when None
STRATEGIES: list[tuple[str, int, float | None, Pruning | None]] = [
    ("32 (paper)", 32, None, None), ("16", 16, None, None), ("8", 8, None, None),
    ("4", 4, None, None), ("32, ftol 1e-6", 32, 1e-6, None), ("8, ftol 1e-6", 8, 1e-6, None),
    ("32, 4 go on after 5 rounds", 32, None, Pruning(5, 4)),
    ("32, 4 go on after 5 rounds, ftol 1e-6", 32, 1e-6, Pruning(5, 4)),
    ("32, 2 go on after 3 rounds, ftol 1e-6", 32, 1e-6, Pruning(3, 2))]


def record_problems(method: str, task: str, episodes: int) -> list[tuple]:
    """Every acquisition problem of a run: (acquisition, θ, box, σ)."""
    return record_calls(local_bo, "maximize_in_box",
                        lambda acquisition, theta, box, sigma, *_, **__:
                        (acquisition, theta.copy(), box, sigma), method, task, episodes)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--method", default="mpd")
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--episodes", type=int, default=150)
    parser.add_argument("--problems", type=Path, help="pickle of recorded problems: read it if it "
                        "exists, else record and write it")
    args = parser.parse_args()
    if args.problems is not None and args.problems.exists():
        problems = pickle.loads(args.problems.read_bytes())
    else:
        problems = record_problems(args.method, args.task, args.episodes)
        if args.problems is not None:
            args.problems.write_bytes(pickle.dumps(problems))
    times = np.zeros((len(problems), len(STRATEGIES)))
    gain = np.zeros_like(times)  # α(z*) − base, relative to the 32-start gain
    for i, (acq, theta, box, sigma) in enumerate(problems):
        base = getattr(acq, "base", 0.0)
        values = []
        for j, (_, k, ftol, pruning) in enumerate(STRATEGIES):
            rng = np.random.default_rng(i)  # nested: k starts are the first k of 32
            t = time.perf_counter()
            _, value = maximize_in_box(acq, theta, box, sigma, k, rng, ftol, pruning)
            times[i, j] = time.perf_counter() - t
            values.append(value - base)
        gain[i] = np.array(values) / max(values[0], 1e-300)
    print(f"{len(problems)} acquisitions of `{args.method} {args.task}` ({args.episodes} episodes), "
          f"d = {problems[0][1].shape[0]}\n")
    print("| starts | median s / query | gain vs 32 starts: median | 10% | min |")
    print("|---|---|---|---|---|")
    for j, (name, *_) in enumerate(STRATEGIES):
        print(f"| {name} | {np.median(times[:, j]):.4f} | {np.median(gain[:, j]):.3f} | "
              f"{np.quantile(gain[:, j], 0.1):.3f} | {gain[:, j].min():.3f} |")


if __name__ == "__main__":
    main()
