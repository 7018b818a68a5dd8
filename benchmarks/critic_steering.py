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

Then the other road by which a prior mean acts: the GP's hyperparameters are fitted to the
residuals y − m(X), so critics that explain part of the window change the fitted noise and
signal, and with them how far the step goes. Per run (any local-BO method, so MPD and an
ABS with `--abs.aggregation flat` can stand beside ABS): the medians over iterations of the
fitted noise, output scale and mean length scale, and of the step's length |Δθ|.
`--episodes N` reads only the iterations up to N learning episodes, to compare runs of
different budgets on the same axis.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

COSINE = "step/cosine_with_flat_prior"


MODEL = ("gp/noise", "gp/outputscale", "gp/lengthscale_mean", "step/norm")


def records(run: Path, episodes: int | None = None) -> list[dict]:
    """The run's metric rows, up to `episodes` learning episodes (None: all)."""
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    return [r for r in rows if episodes is None or r["episodes"] <= episodes]


def model_row(name: str, rows: list[dict]) -> str:
    """Medians over the iterations that logged each of MODEL."""
    cells = [np.median([r[k] for r in rows if k in r]) if any(k in r for r in rows) else None
             for k in MODEL]
    return f"| {name} | " + " | ".join("–" if c is None else f"{c:.3g}" for c in cells) + " |"


def steps(rows: list[dict]) -> list[tuple[float, float, float]]:
    """(cosine, |∇m|/|∂K·α|, outcome) of each iteration whose next center was measured."""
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
    p.add_argument("--episodes", type=int, default=None,
                   help="read only the iterations up to this many learning episodes")
    p.add_argument("--turned", type=float, default=0.5,
                   help="a step is turned when its cosine with the flat-prior step is below this")
    args = p.parse_args()
    print(f"| run | steps | median cosine | turned (< {args.turned}) | reversed (< 0) | "
          "median \\|∇m\\| / \\|∂K·α\\| | mean outcome, turned (n) | other steps (n) |")
    print("|---|---|---|---|---|---|---|---|")
    pooled: list[tuple[float, float, float]] = []
    runs = {f"{run.parent.name}/{run.name}": records(run, args.episodes) for run in args.runs}
    for name, rows in runs.items():
        if any(COSINE in r for r in rows):
            run_steps = steps(rows)
            pooled += run_steps
            print(summary(name, run_steps, args.turned))
    if len(args.runs) > 1:
        print(summary("all", pooled, args.turned))
    print("\n| run | median noise | output scale | mean length scale | step length |")
    print("|---|---|---|---|---|")
    for name, rows in runs.items():
        print(model_row(name, rows))


if __name__ == "__main__":
    main()
