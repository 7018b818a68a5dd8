"""Did the critics turn ABS's steps, and were the turned steps worse? (issue 14, item 5)

    python benchmarks/critic_steering.py benchmarks/out/steer/abs-swimmer-s*

Reads the step metrics that ABS logs each iteration (docs/run-folder.md): the critics' part
|∇m_θ(θ)| and the data's part |∂K·α| of the model's gradient at the center, and the cosine
between the step taken and the step the same GP gives with a flat prior mean. An iteration's
step is "turned" when that cosine is below `--turned` (default 0.5). Its outcome is the change
of the measured center objective from this center to the next (`center_objective`, the mean
of the center's rollouts), the thing the step is meant to raise.

Per run: iterations with a step, the median cosine, the share of turned and of reversed
(cosine < 0) steps, the median ratio |∇m|/|∂K·α|, and the mean outcome of turned and of
other steps; then the same over all runs pooled. Learning is unchanged by these metrics, so a
run can be replayed with today's code (same seed and options) to get them.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

COSINE = "step/cosine_with_flat_prior"


def steps(run: Path) -> list[tuple[float, float, float]]:
    """(cosine, |∇m|/|∂K·α|, outcome) of each iteration whose next center was measured."""
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    out = []
    for row, after in zip(rows, rows[1:], strict=False):
        if COSINE in row and "center_objective" in row and "center_objective" in after:
            ratio = row["step/prior_gradient_norm"] / max(row["step/data_gradient_norm"], 1e-300)
            out.append((row[COSINE], ratio, after["center_objective"] - row["center_objective"]))
    return out


def summary(name: str, rows: list[tuple[float, float, float]], turned: float) -> str:
    if not rows:
        return f"| {name} | 0 | | | | | | |"
    cos, ratio, outcome = (np.array(c) for c in zip(*rows, strict=True))
    bent = cos < turned

    def mean(mask: np.ndarray) -> str:
        return f"{outcome[mask].mean():+.4f} ({mask.sum()})" if mask.any() else "–"

    return (f"| {name} | {len(cos)} | {np.median(cos):.3f} | {bent.mean():.0%} | "
            f"{(cos < 0).mean():.0%} | {np.median(ratio):.3g} | {mean(bent)} | {mean(~bent)} |")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    p.add_argument("--turned", type=float, default=0.5,
                   help="a step is turned when its cosine with the flat-prior step is below this")
    args = p.parse_args()
    print(f"| run | steps | median cosine | turned (< {args.turned}) | reversed (< 0) | "
          "median \\|∇m\\| / \\|∂K·α\\| | mean outcome, turned (n) | other steps (n) |")
    print("|---|---|---|---|---|---|---|---|")
    pooled: list[tuple[float, float, float]] = []
    for run in args.runs:
        rows = steps(run)
        pooled += rows
        print(summary(run.name, rows, args.turned))
    if len(args.runs) > 1:
        print(summary("all", pooled, args.turned))


if __name__ == "__main__":
    main()
