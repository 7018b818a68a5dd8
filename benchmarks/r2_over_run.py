"""The critics' logged R² over a long run, beside the window's own ceiling at its checkpoints.

`r2_ceiling.py --out CEILING.json` measures, on checkpoints copied as a run went, what a
predictor that knows the true returns scores on that window (played as each policy was). This
script puts those points beside the run's logged `critics/r2_aggregate` (and the held-out one),
as medians over bins of episodes, so that one can see whether the critics fall behind what is
reachable or whether what is reachable falls.

    python benchmarks/r2_over_run.py --run RUN_DIR --ceiling CEILING.json [--run ... --ceiling ...]
        [--bin 500] [--plot results/r2-over-run.png]

Each `--ceiling` file belongs to the `--run` at the same position. Prints one Markdown table per
run: per bin the logged medians and the ceilings measured inside it.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from bps.run.records import FIRST_SCORED_ITERATION, read_metrics

CEILING = "r2_J_known_as_played_corrected"
"""The ceiling plotted: true returns as played, with the fresh means' own noise taken out."""


def bin_of(episodes: int, width: int) -> int:
    """The bin (k·width, (k+1)·width] that a record or checkpoint at `episodes` falls in."""
    return max(episodes - 1, 0) // width


def logged_bins(rows: list[dict[str, Any]], key: str, width: int) -> dict[int, float]:
    """Median of `key` per bin (k·width, (k+1)·width] of episodes (iterations ≥ 3)."""
    groups: dict[int, list[float]] = {}
    for r in rows:
        v = r.get(key)
        if r.get("iteration", 0) >= FIRST_SCORED_ITERATION and v is not None and np.isfinite(v):
            groups.setdefault(bin_of(int(r["episodes"]), width), []).append(float(v))
    return {k: float(np.median(v)) for k, v in sorted(groups.items())}


def ceiling_key(row: dict[str, Any]) -> str:
    """As played where the checkpoint kept its normalizers, else under today's (no normalizer)."""
    return CEILING if "r2_J_known_as_played" in row else "r2_J_known_corrected"


def table(run: Path, ceiling: list[dict[str, Any]], width: int) -> str:
    rows = read_metrics(run)
    logged = logged_bins(rows, "critics/r2_aggregate", width)
    held = logged_bins(rows, "critics/r2_aggregate_held_out", width)
    lines = [f"{run.name}", "",
             "| episodes | logged R² (median) | held out | ceiling at checkpoints (episodes: value) |",
             "|---|---|---|---|"]
    for k, value in logged.items():
        inside = [c for c in ceiling if bin_of(c["episodes"], width) == k]
        points = ", ".join(f"{c['episodes']}: {c[ceiling_key(c)]:.2f}" for c in inside) or "–"
        h = f"{held[k]:.3f}" if k in held else "–"
        lines.append(f"| {k * width}–{(k + 1) * width} | {value:.3f} | {h} | {points} |")
    return "\n".join(lines)


def plot(runs: list[Path], ceilings: list[list[dict[str, Any]]], width: int, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for i, (run, ceiling) in enumerate(zip(runs, ceilings, strict=True)):
        color = f"C{i}"
        logged = logged_bins(read_metrics(run), "critics/r2_aggregate", width)
        ax.plot([(k + 0.5) * width for k in logged], list(logged.values()), "-", color=color,
                label=f"{run.name}: critics (median per {width} episodes)")
        points = sorted((c["episodes"], c[ceiling_key(c)]) for c in ceiling)
        if points:
            ax.plot(*zip(*points, strict=True), "o--", color=color, alpha=0.7,
                    label=f"{run.name}: true returns (ceiling)")
    ax.axhline(0.5, color="grey", lw=0.8, ls=":")
    ax.set_xlabel("learning episodes")
    ax.set_ylabel("window R²")
    ax.set_ylim(-1, 1)
    ax.legend(fontsize=7)
    fig.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=120)


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--run", type=Path, action="append", required=True)
    p.add_argument("--ceiling", type=Path, action="append", required=True)
    p.add_argument("--bin", type=int, default=500)
    p.add_argument("--plot", type=Path, default=None)
    args = p.parse_args()
    if len(args.run) != len(args.ceiling):
        p.error("give one --ceiling file per --run, in the same order")
    ceilings = [json.loads(c.read_text()) for c in args.ceiling]
    for run, ceiling in zip(args.run, ceilings, strict=True):
        print(table(run, ceiling, args.bin), end="\n\n")
    if args.plot is not None:
        plot(args.run, ceilings, args.bin, args.plot)


if __name__ == "__main__":
    main()
