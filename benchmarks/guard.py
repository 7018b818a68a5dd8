"""The learning guard: did a change that is not bit-identical keep the learning? (issue 15)

    python benchmarks/guard.py --new benchmarks/out/guard/abs-hopper-s* \
        --old benchmarks/out/guard-paper-abs/abs-paper-hopper-s*
    python benchmarks/guard.py --new benchmarks/out/guard/abs-swimmer-s* \
        --old-values 0.433 0.447 0.986 0.464 0.445     # per-seed values of a campaign not on disk
    python benchmarks/guard.py --new benchmarks/out/gate/abs-gated-swimmer-s* \
        --new-values 0.479 0.985 --old-values ...      # folders plus seeds whose folders were lost

For each group of run folders: the per-seed best discounted objective (`best_objective`) and
best return of the last record, whether the run finished (only finished runs are compared),
and for ABS the median aggregated validation R² over iterations ≥ 3 and, with the weight gate,
the share of iterations whose step used a flat prior mean; then mean ± standard
error, and Welch's t and two-sided p between the groups' best discounted objectives.
"Within the band" means the new mean lies inside the old mean ± 2 standard errors.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats

from bps.report.stats import mean_and_error, standard_error
from bps.run.records import FINAL_POLICY, late_median


def seed_row(run: Path) -> dict[str, float] | None:
    """None for a run that has logged nothing yet."""
    path = run / "metrics.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    if not rows:
        return None
    config = json.loads((run / "config.json").read_text())["config"]
    gated = [r["critics/gated"] for r in rows if "critics/gated" in r]  # --abs.weight-gate
    return {"objective": rows[-1]["best_objective"], "return": rows[-1]["best_return"],
            "episodes": rows[-1]["episodes"], "budget": config["run"]["episodes"],
            "finished": (run / FINAL_POLICY).exists(),
            "r2": late_median(rows, "critics/r2_aggregate"),
            "gated": float(np.mean(gated)) if gated else float("nan")}


def describe(name: str, values: np.ndarray) -> str:
    if len(values) == 0:
        return f"{name}: no finished run yet"
    return f"{name}: {mean_and_error(values)} (n = {len(values)})"


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--new", type=Path, nargs="*", default=[])
    p.add_argument("--old", type=Path, nargs="*", default=[])
    for group in ("new", "old"):
        p.add_argument(f"--{group}-values", type=float, nargs="*", default=[],
                       help=f"per-seed best discounted objectives of {group} runs not on disk "
                            "(added to its folders' finished runs)")
    args = p.parse_args()
    if not (args.new or args.new_values):
        p.error("give the new group as run folders (--new) or per-seed values (--new-values)")
    groups = {"new": args.new, "old": args.old}
    values: dict[str, np.ndarray] = {}
    for name, runs in groups.items():
        if not runs:
            continue
        print(f"| {name} run | best discounted | best return | episodes / budget | finished "
              "| median R² (it ≥ 3) | iterations gated |")
        print("|---|---|---|---|---|---|---|")
        logged = [(run, row) for run in sorted(runs) if (row := seed_row(run)) is not None]
        rows = [row for _, row in logged]
        for run, row in logged:
            gated = "–" if np.isnan(row["gated"]) else f"{row['gated']:.0%}"
            print(f"| {run.name} | {row['objective']:.3f} | {row['return']:.1f} | "
                  f"{row['episodes']} / {row['budget']} | {'yes' if row['finished'] else 'no'} "
                  f"| {row['r2']:.2f} | {gated} |")
        values[name] = np.array([r["objective"] for r in rows if r["finished"]])
        print()
    for name, extra in (("new", args.new_values), ("old", args.old_values)):
        if extra:
            values[name] = np.concatenate([values.get(name, np.array([])), extra])
    for name, v in values.items():
        print(describe(name, v))
    if "old" in values and len(values["old"]) > 1 and len(values["new"]) > 1:
        t, pval = stats.ttest_ind(values["new"], values["old"], equal_var=False)
        old = values["old"]
        band = 2 * standard_error(old)
        inside = abs(values["new"].mean() - old.mean()) <= band
        print(f"Welch's t = {t:.2f}, p = {pval:.2f}; new mean {'inside' if inside else 'OUTSIDE'} "
              f"the old mean ± 2 SE ({old.mean() - band:.3f} … {old.mean() + band:.3f})")


if __name__ == "__main__":
    main()
