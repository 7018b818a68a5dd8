"""Issue 14's acceptance, read from run folders: the critics' R² and the cost of an iteration.

    bps run abs swimmer --seed 1 --episodes 400 --out runs/acc-swimmer
    bps run abs hopper --seed 1 --episodes 600 --out runs/acc-hopper
    python benchmarks/acceptance.py runs/acc-swimmer runs/acc-hopper

For each run, over the iterations numbered 3 and later that logged critic scores:
- the median `critics/r2_aggregate`, the prior mean's R² on the window (the goal: ≥ 0.5);
- the median `critics/r2_aggregate_held_out`, where the run logged it (fitted weights);
- the median `critics/r2_best`, the best single critic's R²: what the paper reports;
- the pooled cost (Σ time/total − Σ time/evaluation) / Σ time/simulation over all iterations
  (re-evaluation left out; the goal: ≤ 10).

`--fit` prints a second table, how the GP fitted those runs and where the steps went: the share
of scored iterations whose weight gate was open, the medians of the GP's fitted noise and signal
(outputscale) over the iterations after the first, the share of steps capped, and the best
discounted objective at the last iteration read.

`--episodes N` reads only the iterations that ended within N learning episodes, so a longer run
stands for the acceptance-length run of the same seed: a run's iterations do not depend on its
budget (a budget can be raised on resume), only the last, cut-short one differs.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bps.run.records import FIRST_SCORED_ITERATION, METRICS_FILE, late_median, read_metrics

R2_GOAL, COST_GOAL = 0.5, 10.0
KEYS = ("critics/r2_aggregate", "critics/r2_aggregate_held_out", "critics/r2_best")


def summary(rows: list[dict[str, float]]) -> dict[str, float]:
    """The medians of `KEYS` over iterations ≥ 3 (NaN where none logged it) and the pooled
    learning cost."""
    out = {key: late_median(rows, key) for key in KEYS}
    total = sum(r.get("time/total", 0.0) for r in rows)
    evaluation = sum(r.get("time/evaluation", 0.0) for r in rows)
    simulation = sum(r.get("time/simulation", 0.0) for r in rows)
    out["cost"] = (total - evaluation) / simulation if simulation > 0 else float("nan")
    out["iterations"] = float(sum(r["iteration"] >= FIRST_SCORED_ITERATION for r in rows))
    return out


def fit_summary(rows: list[dict[str, float]]) -> dict[str, float]:
    """The gate's open share over iterations ≥ 3, the medians of the GP's noise and outputscale
    over iterations ≥ 1, the share of steps capped, and the last best discounted objective."""
    scored = [r for r in rows if r["iteration"] >= FIRST_SCORED_ITERATION and "critics/gated" in r]
    steps = [r["step/capped"] for r in rows if "step/capped" in r and r["iteration"] >= 1]
    return {"open": 1 - sum(r["critics/gated"] for r in scored) / len(scored) if scored
            else float("nan"),
            "noise": late_median(rows, "gp/noise", first=1),
            "outputscale": late_median(rows, "gp/outputscale", first=1),
            "capped": sum(steps) / len(steps) if steps else float("nan"),
            "best": rows[-1]["best_objective"] if rows else float("nan")}


def within(rows: list[dict[str, float]], episodes: int | None) -> list[dict[str, float]]:
    """The records of the iterations that ended within `episodes` learning episodes (all of them
    for None)."""
    return rows if episodes is None else [r for r in rows if r["episodes"] <= episodes]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", type=Path, nargs="+")
    parser.add_argument("--episodes", type=int, default=None,
                        help="read only the iterations that ended within this many learning "
                             "episodes (e.g. 400 of a 1,000-episode Swimmer run)")
    parser.add_argument("--fit", action="store_true",
                        help="also print the gate's open share, the GP's fitted noise and signal, "
                             "the share of capped steps and the best discounted objective")
    args = parser.parse_args()
    missing = [str(run) for run in args.runs if not (run / METRICS_FILE).is_file()]
    if missing:
        parser.error(f"no {METRICS_FILE} in {', '.join(missing)}: expected run folders "
                     "written by `bps run` or `bps sweep`")
    print("| run | iterations ≥ 3 | median R² aggregate | held out | best critic (paper's) "
          "| learning cost / simulation | goal met |")
    print("|---|---|---|---|---|---|---|")
    for run in args.runs:
        s = summary(within(read_metrics(run), args.episodes))
        met = s["critics/r2_aggregate"] >= R2_GOAL and s["cost"] <= COST_GOAL
        print(f"| {run} | {s['iterations']:.0f} | {s['critics/r2_aggregate']:.3f} "
              f"| {s['critics/r2_aggregate_held_out']:.3f} | {s['critics/r2_best']:.3f} "
              f"| {s['cost']:.1f}× | {'yes' if met else 'no'} |")
    if args.fit:
        print("\n| run | gate open | GP noise | GP outputscale | steps capped | best discounted |")
        print("|---|---|---|---|---|---|")
        for run in args.runs:
            f = fit_summary(within(read_metrics(run), args.episodes))
            print(f"| {run} | {f['open']:.0%} | {f['noise']:.4f} | {f['outputscale']:.3f} "
                  f"| {f['capped']:.0%} | {f['best']:.3f} |")


if __name__ == "__main__":
    main()
