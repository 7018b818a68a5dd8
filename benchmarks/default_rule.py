"""The rule that chooses the default `abs`, applied to recorded per-seed values.

    python benchmarks/default_rule.py results/decisions/2026-12-25-default-abs.json

The rule (written out in results/decisions/2026-12-25-default-abs.md):

1. Candidates: configurations that are one setting on every task (only the task table of
   ALGORITHM §8 varies) with at least 10 Swimmer seeds at 1,000 episodes and 5 Hopper seeds at
   5,000 episodes.
2. Score: the mean over the two tasks of the candidate's mean best discounted objective divided
   by MPD's mean on the same task.
3. The top scorer T, and every candidate whose normalized per-seed values are not different
   from T's on either task (two-sided permutation test of the difference of means, p ≥ 0.05 on
   both), are within noise of T.
4. Of those, the one with the fewest departures from the paper's ABS wins; ties go to the score.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from bps.report.stats import mean_and_error, permutation_p

TASKS = ("swimmer", "hopper")
MIN_SEEDS = {"swimmer": 10, "hopper": 5}
ALPHA = 0.05


def normalized(values: list[float], mpd: list[float]) -> np.ndarray:
    return np.asarray(values, float) / float(np.mean(mpd))


def decide(data: dict) -> tuple[str, list[str]]:
    """The chosen candidate and the lines that show why."""
    mpd, lines = data["mpd"], []
    eligible = {}
    for name, c in data["candidates"].items():
        seeds = {t: len(c[t]) for t in TASKS}
        ok_seeds = all(seeds[t] >= MIN_SEEDS[t] for t in TASKS)
        if not (c["one_configuration"] and ok_seeds):
            why = c.get("why_not", f"seeds {seeds}")
            lines.append(f"- `{name}`: not a candidate ({why})")
            continue
        eligible[name] = {t: normalized(c[t], mpd[t]) for t in TASKS}
    scores = {n: float(np.mean([v[t].mean() for t in TASKS])) for n, v in eligible.items()}
    lines.append("\n| candidate | " + " | ".join(f"{t} ÷ MPD" for t in TASKS) +
                 " | score | departures |\n|---|---|---|---|---|")
    for name in sorted(scores, key=lambda n: -scores[n]):
        v = eligible[name]
        lines.append(f"| `{name}` | " + " | ".join(mean_and_error(v[t]) for t in TASKS) +
                     f" | {scores[name]:.3f} | {len(data['candidates'][name]['departures'])} |")
    top = max(scores, key=lambda n: scores[n])
    close = [top]
    lines.append(f"\nTop score: `{top}`. Permutation p against it, per task:")
    for name in scores:
        if name == top:
            continue
        p = {t: permutation_p(eligible[name][t], eligible[top][t]) for t in TASKS}
        within = all(p[t] >= ALPHA for t in TASKS)
        lines.append(f"- `{name}`: " + ", ".join(f"{t} p = {p[t]:.3f}" for t in TASKS) +
                     (" (within noise)" if within else " (not within noise)"))
        if within:
            close.append(name)
    chosen = min(close, key=lambda n: (len(data["candidates"][n]["departures"]), -scores[n]))
    lines.append(f"\nWithin noise of the top: {', '.join(f'`{n}`' for n in close)}; fewest "
                 f"departures from the paper: **`{chosen}`**.")
    return chosen, lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("data", type=Path)
    args = parser.parse_args()
    _, lines = decide(json.loads(args.data.read_text()))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
