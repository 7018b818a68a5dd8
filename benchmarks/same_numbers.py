"""Two runs of the same command on two versions of the code: did a change alter any number,
and where did the time go?

    # the same run on the old and the new code (e.g. two git worktrees), then:
    python benchmarks/same_numbers.py OLD_RUN_DIR NEW_RUN_DIR [--learning] [--ignore KEY ...]

Compares every metric but the timings, iteration by iteration, and prints the seconds per part
(summed over the run) of each and their ratio. Exits with status 1 when a metric differs.
--learning compares only what learning computes: not the measurement of the candidates (the
best so far, the re-evaluation counts and the test R², which a re-evaluation schedule or a
test-R² definition may change without changing a step).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

MEASUREMENT = {"best_return", "best_objective", "eval_episodes", "eval/candidates", "eval/episodes",
               "critics/test_r2", "gp/test_r2"}
"""Keys of the measurement, not of learning (--learning leaves them out)."""


def load(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--learning", action="store_true")
    parser.add_argument("--ignore", nargs="*", default=[])
    args = parser.parse_args()
    old, new = load(args.old), load(args.new)
    ignored = set(args.ignore) | (MEASUREMENT if args.learning else set())
    shared = ({k for m in old for k in m} & {k for m in new for k in m}) - ignored
    for name, rows in (("old", old), ("new", new)):
        extra = sorted({k for m in rows for k in m} - shared)
        if extra:
            print(f"keys only in the {name} run (not compared): {', '.join(extra)}")
    untimed = [[{k: v for k, v in m.items() if k in shared and not k.startswith("time/")}
                for m in rows] for rows in (old, new)]
    first = next((i for i, (a, b) in enumerate(zip(*untimed, strict=False)) if a != b), None)
    different = len(old) != len(new) or first is not None
    if different:
        print(f"DIFFERENT: {len(old)} vs {len(new)} iterations; first difference at "
              f"iteration {first if first is not None else min(len(old), len(new))}")
    else:
        print(f"identical metrics over {len(old)} iterations")
    keys = sorted({k for m in old + new for k in m if k.startswith("time/") and k != "time/elapsed"})
    print("\n| part | old s | new s | old / new |\n|---|---|---|---|")
    for k in keys:
        a, b = (sum(m.get(k, 0.0) for m in rows) for rows in (old, new))
        print(f"| {k[5:]} | {a:.1f} | {b:.1f} | {a / b if b else float('nan'):.2f}× |")
    if different:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
