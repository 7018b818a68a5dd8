"""Where ABS's steps took the center: after capped and after uncapped steps, read from run folders.

    python benchmarks/step_outcomes.py benchmarks/out/v5/abs-critic-v5-hopper-s*

ABS steps Δ = lr·Σ′⁻¹μ′ and, when mean_j |Δ_j| exceeds the upper length-scale bound b, shrinks
Δ to that length (`step/capped` = 1; ALGORITHM §5). For every logged iteration whose next
iteration is logged too, this pairs the step with the change of the measured center objective,
J(next center) − J(center), each the mean of the center's E learning episodes. Per group of runs
(every folder given, pooled) it prints, for capped and for uncapped steps: how many, the mean
change ± its standard error, and the share of steps after which the center lost more than
`--fall` (a fall: on Hopper, a policy that tips over at once).

The two kinds of step are not a controlled comparison: a step is capped where the model's
ascent is steep, which is not where it is flat. Both measured centers are noisy; their noise
adds spread to both columns, and the change after a center that was measured high by luck is
biased down for either kind alike.
"""

from __future__ import annotations

import argparse
from itertools import pairwise
from pathlib import Path

import numpy as np

from bps.report.stats import standard_error
from bps.run.records import METRICS_FILE, read_metrics


def center_moves(rows: list[dict[str, float]]) -> dict[str, list[float]]:
    """J(next center) − J(center) after each logged step, split by whether it was capped."""
    moves: dict[str, list[float]] = {"capped": [], "uncapped": []}
    for now, after in pairwise(rows):
        if "step/capped" in now and after["iteration"] == now["iteration"] + 1:
            kind = "capped" if now["step/capped"] else "uncapped"
            moves[kind].append(after["center_objective"] - now["center_objective"])
    return moves


def summary(values: list[float], fall: float) -> str:
    x = np.array(values)
    if len(x) == 0:
        return "0 steps"
    return (f"{len(x)} steps, {x.mean():+.4f} ± {standard_error(x):.4f}, "
            f"fell by more than {fall:g} after {(x < -fall).mean():.0%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run folders, pooled")
    parser.add_argument("--fall", type=float, default=0.2,
                        help="a loss of the center objective counted as a fall")
    args = parser.parse_args()
    missing = [str(run) for run in args.runs if not (run / METRICS_FILE).is_file()]
    if missing:
        parser.error(f"no {METRICS_FILE} in {', '.join(missing)}: expected run folders "
                     "written by `bps run` or `bps sweep`")
    pooled: dict[str, list[float]] = {"capped": [], "uncapped": []}
    for run in args.runs:
        for kind, values in center_moves(read_metrics(run)).items():
            pooled[kind].extend(values)
    print(f"{len(args.runs)} runs, J(next center) − J(center):")
    for kind, values in pooled.items():
        print(f"  {kind:>8}: {summary(values, args.fall)}")


if __name__ == "__main__":
    main()
