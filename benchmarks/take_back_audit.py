"""How --bo.take-back judged a run's centers, read from its metrics (issue 14, sessions 25–26).

    python benchmarks/take_back_audit.py RUN_DIR [RUN_DIR ...]

For each run (κ from its config.json), over the iterations that logged `center/fall`:
- judged: new centers compared with the last kept one;
- fell: their fall was above κ standard errors;
- given up: the iteration went on from the kept center (`center/taken_back` = 1);
- let through: fell, but kept because `take_back_limit` centers in a row were given up already;
- reversed: fell against the kept center's old measurement, but not against its new one
  (`--bo.take-back-recheck`: the kept center played again in the same iteration);
- the largest let-through drops of the re-evaluated center objective (`center_objective` of
  the iteration before, and of the one that kept the fallen center), the stalls v8's limit let in.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from bps.run.records import read_config, read_metrics

FALL, TAKEN, RECHECKED = "center/fall", "center/taken_back", "center/fall_rechecked"


class Audit:
    """The counts above; `let_through`: (iteration, center objective before, after) of each fall
    the limit let through. (A plain class: a script loaded by path cannot hold a dataclass.)"""

    def __init__(self) -> None:
        self.judged = self.fell = self.given_up = self.reversed = 0
        self.let_through: list[tuple[int, float, float]] = []


def audit(rows: list[dict[str, Any]], kappa: float) -> Audit:
    out, before = Audit(), None
    for row in rows:
        if FALL in row and TAKEN in row:
            out.judged += 1
            fell = row[FALL] > kappa
            out.fell += fell
            out.given_up += row[TAKEN] > 0
            if fell and row[TAKEN] == 0:
                if RECHECKED in row and not row[RECHECKED] > kappa:
                    out.reversed += 1
                elif before is not None:
                    out.let_through.append((int(row["iteration"]), before, row["center_objective"]))
        if "center_objective" in row:
            before = row["center_objective"]
    return out


def report(name: str, a: Audit, largest: int = 5) -> str:
    drops = sorted(a.let_through, key=lambda t: t[2] - t[1])[:largest]
    listed = ", ".join(f"it {i}: {b:.3f}→{c:.3f}" for i, b, c in drops) or "none"
    return (f"{name}: judged {a.judged}, fell {a.fell}, given up {a.given_up}, "
            f"reversed by the recheck {a.reversed}, let through {len(a.let_through)} "
            f"(largest drops: {listed})")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    args = parser.parse_args(argv)
    for run in args.runs:
        kappa = read_config(run).bo.take_back
        if kappa <= 0:
            print(f"{run.name}: no take-back (--bo.take-back 0)")
            continue
        print(report(run.name, audit(read_metrics(run), kappa)))


if __name__ == "__main__":
    main()
