"""Where ABS's steps took the center: after capped and uncapped steps, or gated and weighed ones.

    python benchmarks/step_outcomes.py benchmarks/out/v5/abs-critic-v5-hopper-s*
    python benchmarks/step_outcomes.py --by gate benchmarks/out/s20-gated/abs-gated-swimmer-s*

ABS steps Δ = lr·Σ′⁻¹μ′ and, when mean_j |Δ_j| exceeds the upper length-scale bound b, shrinks
Δ to that length (`step/capped` = 1; ALGORITHM §5). For every logged iteration whose next
iteration is logged too, this pairs the step with the change of the measured center objective,
J(next center) − J(center), each the mean of the center's E learning episodes. Per group of runs
(every folder given, pooled) it prints, for capped and for uncapped steps: how many, the mean
change ± its standard error, and the share of steps after which the center lost more than
`--fall` (a fall: on Hopper, a policy that tips over at once). `--by gate` splits the steps by
the weight gate instead (`critics/gated`: 1 where the step used the flat prior mean, 0 where it
used the critics' weights; runs with `--abs.weight-gate held-out`).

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

from bps.report.stats import mean_and_error
from bps.run.records import METRICS_FILE, read_metrics

SPLITS = {"capped": ("step/capped", "capped", "uncapped"),
          "gate": ("critics/gated", "gated", "weighed")}
"""--by: the logged flag that splits the steps, and the names of its groups (flag 1, flag 0)."""


def center_moves(rows: list[dict[str, float]], by: str = "capped") -> dict[str, list[float]]:
    """J(next center) − J(center) after each logged step, split by the flag `SPLITS[by]`."""
    key, yes, no = SPLITS[by]
    moves: dict[str, list[float]] = {yes: [], no: []}
    for now, after in pairwise(rows):
        if "step/capped" in now and key in now and after["iteration"] == now["iteration"] + 1:
            moves[yes if now[key] else no].append(after["center_objective"] - now["center_objective"])
    return moves


def summary(values: list[float], fall: float) -> str:
    x = np.array(values)
    if len(x) == 0:
        return "0 steps"
    return (f"{len(x)} steps, {mean_and_error(x, 4, signed=True)}, "
            f"fell by more than {fall:g} after {(x < -fall).mean():.0%}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+", help="run folders, pooled")
    parser.add_argument("--by", choices=list(SPLITS), default="capped",
                        help="split the steps by the cap or by the weight gate")
    parser.add_argument("--fall", type=float, default=0.2,
                        help="a loss of the center objective counted as a fall")
    args = parser.parse_args()
    missing = [str(run) for run in args.runs if not (run / METRICS_FILE).is_file()]
    if missing:
        parser.error(f"no {METRICS_FILE} in {', '.join(missing)}: expected run folders "
                     "written by `bps run` or `bps sweep`")
    _, yes, no = SPLITS[args.by]
    pooled: dict[str, list[float]] = {yes: [], no: []}
    for run in args.runs:
        for kind, values in center_moves(read_metrics(run), args.by).items():
            pooled[kind].extend(values)
    print(f"{len(args.runs)} runs, J(next center) − J(center):")
    for kind, values in pooled.items():
        print(f"  {kind:>8}: {summary(values, args.fall)}")


if __name__ == "__main__":
    main()
