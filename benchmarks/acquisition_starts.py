"""Acquisition: 32 random starts (the paper) against fewer starts, on the real GPs of a run.

    python benchmarks/acquisition_starts.py --method mpd --task hopper --episodes 150

Records every acquisition problem of a short run (the fitted GP and the center), then solves each
with each number of starts (the same random starts, nested) and reports the time per query and
the acquisition value reached, relative to the 32-start value (MPD's α is the expected
μ′ᵀΣ′⁻¹μ′ after the query; its increase over α(θ)'s base is what the query buys).
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

import bps
import bps.methods.local_bo as local_bo
from bps.acquisition.optimize import maximize_in_box

STARTS = [32, 16, 8, 4, 2]


def record_problems(method: str, task: str, episodes: int) -> list[tuple]:
    problems = []

    def spy(acquisition, theta, box, sigma, restarts, rng):  # type: ignore[no-untyped-def]
        problems.append((acquisition, theta.copy(), box, sigma))
        return maximize_in_box(acquisition, theta, box, sigma, restarts, rng)

    local_bo.maximize_in_box = spy  # type: ignore[assignment]
    with tempfile.TemporaryDirectory() as out:
        bps.run(bps.make_config(method, task, episodes=episodes, workers=1, out=Path(out) / "run"))
    local_bo.maximize_in_box = maximize_in_box  # type: ignore[assignment]
    return problems


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--method", default="mpd")
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--episodes", type=int, default=150)
    args = parser.parse_args()
    problems = record_problems(args.method, args.task, args.episodes)
    times = np.zeros((len(problems), len(STARTS)))
    gain = np.zeros_like(times)  # α(z*) − base, relative to the 32-start gain
    for i, (acq, theta, box, sigma) in enumerate(problems):
        base = getattr(acq, "base", 0.0)
        values = []
        for j, k in enumerate(STARTS):
            rng = np.random.default_rng(i)  # nested: k starts are the first k of 32
            t = time.perf_counter()
            _, value = maximize_in_box(acq, theta, box, sigma, k, rng)
            times[i, j] = time.perf_counter() - t
            values.append(value - base)
        gain[i] = np.array(values) / max(values[0], 1e-300)
    print(f"{len(problems)} acquisitions of `{args.method} {args.task}` ({args.episodes} episodes), "
          f"d = {problems[0][1].shape[0]}\n")
    print("| starts | median s / query | gain vs 32 starts: median | 10% | min |")
    print("|---|---|---|---|---|")
    for j, k in enumerate(STARTS):
        print(f"| {k} | {np.median(times[:, j]):.4f} | {np.median(gain[:, j]):.3f} | "
              f"{np.quantile(gain[:, j], 0.1):.3f} | {gain[:, j].min():.3f} |")


if __name__ == "__main__":
    main()
