"""Seconds per iteration of finished or partial runs, by part, and what a full budget would take.

    python benchmarks/iteration_cost.py runs/mpd-hopper-s2 [more run folders] [--budget 14000]

For each run folder: the pooled ratios time/total ÷ time/simulation (re-evaluation included)
and (time/total − time/evaluation) ÷ time/simulation (learning only), the
mean seconds per iteration of every part, and, with --budget, the wall-clock a run of that many
learning episodes would take at this run's mean cost per learning episode.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--budget", type=int, default=0)
    args = parser.parse_args()
    print("| run | iterations | episodes | total / simulation | learning / simulation | "
          "s per iteration: " + " | ".join(PARTS) + " | projected |")
    print("|---|---|---|---|---|" + "---|" * len(PARTS) + "---|")
    for run in args.runs:
        rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
        total = {k: sum(r.get(f"time/{k}", 0.0) for r in rows) for k in PARTS}
        sim = total["simulation"]
        episodes = rows[-1]["episodes"]
        projected = (f"{total['total'] / episodes * args.budget / 3600:.2f} h for "
                     f"{args.budget:,}" if args.budget else "–")
        print(f"| {run.name} | {len(rows)} | {episodes} | {total['total'] / sim:.1f}× | "
              f"{(total['total'] - total['evaluation']) / sim:.1f}× | "
              + " | ".join(f"{total[k] / len(rows):.2f}" for k in PARTS) + f" | {projected} |")


PARTS = ["total", "simulation", "gp_fit", "acquisition", "critic_training", "critic_validation",
         "step", "evaluation", "other"]

if __name__ == "__main__":
    main()
