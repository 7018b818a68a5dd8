"""The learning guard: did a change that is not bit-identical keep the learning?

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
error, and Welch's t and two-sided p between the groups' best discounted objectives, with the
permutation test's p of the difference of means beside it (exact up to 200,000 splits of the
pooled seeds, else 200,000 seeded random ones): Welch's t assumes near-normal means, which a
bimodal task with 5–15 seeds does not give.
"Within the band" means the new mean lies inside the old mean ± 2 standard errors.

With `--plateau T` (Swimmer's ~50-return local optimum lies at 0.40–0.54, the seeds that leave
it reach 0.69–0.99), each group also counts its seeds above T, and Fisher's exact test says
whether the two groups leave the plateau at different rates. On a bimodal task that count, not
the mean, is what separates methods, and with 5–15 seeds a group's mean moves by a whole
escape.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from scipy import stats

from bps.report.stats import mean_and_error, permutation_p, standard_error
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


def plateau_counts(values: dict[str, np.ndarray], threshold: float) -> str:
    """Each group's seeds above `threshold`, and Fisher's exact two-sided p between two groups."""
    above = {name: int((v > threshold).sum()) for name, v in values.items()}
    lines = [f"{name}: {above[name]} of {len(v)} seeds above {threshold:g}"
             for name, v in values.items()]
    if len(values) == 2:
        table = [[above[name], len(v) - above[name]] for name, v in values.items()]
        lines.append(f"Fisher's exact p = {stats.fisher_exact(table).pvalue:.2f} "
                     "(null hypothesis: both leave the plateau at one rate)")
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--new", type=Path, nargs="*", default=[])
    p.add_argument("--old", type=Path, nargs="*", default=[])
    p.add_argument("--plateau", type=float, default=None,
                   help="count the seeds above this best discounted objective (Swimmer: 0.6) and "
                        "compare the groups' counts by Fisher's exact test")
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
    if args.plateau is not None:
        print(plateau_counts(values, args.plateau))
    if "old" in values and len(values["old"]) > 1 and len(values["new"]) > 1:
        t, pval = stats.ttest_ind(values["new"], values["old"], equal_var=False)
        old = values["old"]
        band = 2 * standard_error(old)
        inside = abs(values["new"].mean() - old.mean()) <= band
        print(f"Welch's t = {t:.2f}, p = {pval:.2f}; new mean {'inside' if inside else 'OUTSIDE'} "
              f"the old mean ± 2 SE ({old.mean() - band:.3f} … {old.mean() + band:.3f})")
        print(f"permutation test of the difference of means: p = "
              f"{permutation_p(values['new'], old):.3f}")


if __name__ == "__main__":
    main()
