"""Two runs of the same command on two versions of the code: did a change alter any number,
and where did the time go?

    # the same run on the old and the new code (e.g. two git worktrees), then:
    python benchmarks/same_numbers.py OLD_RUN_DIR NEW_RUN_DIR [--learning] [--ignore KEY ...]

Compares every metric but the timings, iteration by iteration (`bps.report.compare`), and
prints the seconds per part (summed over the run) of each and their ratio. Exits with status 1
when a metric differs. --learning compares only what learning computes: not the measurement of
the candidates (the best so far, the re-evaluation counts and the test R², which a
re-evaluation schedule or a test-R² definition may change without changing a step).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from bps.report.compare import compare, seconds_by_part
from bps.run.records import read_metrics


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--learning", action="store_true")
    parser.add_argument("--ignore", nargs="*", default=[])
    args = parser.parse_args()
    old, new = read_metrics(args.old), read_metrics(args.new)
    result = compare(old, new, learning=args.learning, ignore=args.ignore)
    for name, extra in (("old", result.only_old), ("new", result.only_new)):
        if extra:
            print(f"keys only in the {name} run (not compared): {', '.join(extra)}")
    print(result.describe())
    a, b = seconds_by_part(old), seconds_by_part(new)
    print("\n| part | old s | new s | old / new |\n|---|---|---|---|")
    for k in sorted(set(a) | set(b)):
        x, y = a.get(k, 0.0), b.get(k, 0.0)
        print(f"| {k} | {x:.1f} | {y:.1f} | {x / y if y else float('nan'):.2f}× |")
    if not result.identical:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
