"""Learning curves, tables and figures from run folders alone (`bps report`)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

from bps.errors import BPSError
from bps.report.comparisons import write_comparisons
from bps.report.costs import write_costs
from bps.report.curves import METRICS, find_runs_checked, has_axis, plot_learning_curves
from bps.report.figures import plot_ablation, plot_r_squared
from bps.report.output import claim_folder
from bps.report.table import (
    as_task_measures,
    build_rows,
    with_centers_only,
    write_seeds,
    write_table,
)

OUTPUTS = {"table": "table.md", "csv": "table.csv", "seeds": "seeds.csv", "curves": "curves.png",
           "fig3": "fig3.png", "fig3_return": "fig3-return.png",
           "curves_env_steps": "curves-env-steps.png", "curves_seconds": "curves-seconds.png",
           "costs": "costs.md", "comparisons": "comparisons.md", "ablation": "ablation.png",
           "r_squared": "r_squared.png", "missing": "missing.txt"}
"""The file names of a report, the only place they are chosen. In a report's folder every one
of them that a report does not write this time is removed, so that no file describes runs that
are no longer there; other files (landscape.png, a README) are left alone."""


class Report(NamedTuple):
    files: list[Path]
    missing: list[str]
    """Runs without any logged iteration, runs stopped well before their budget, folders that are
    not BPS runs and metrics lines that could not be read."""


def make_report(folders: list[Path], out: Path, force: bool = False) -> Report:
    """Table, cost split, curves (against learning episodes, environment steps and wall-clock
    seconds), ablation and R² figures from the run folders, into `out`.

    `out` must be new, empty or an earlier report's folder; `force` writes into another folder
    (replacing files with the report's names)."""
    runs, problems = find_runs_checked(folders)
    if not runs:
        found = f" ({'; '.join(problems)})" if problems else ""
        raise BPSError(f"No run folders under {', '.join(map(str, folders))}{found}: expected "
                       "folders written by `bps run` or `bps sweep` (with config.json).")
    missing = [f"{r.folder.name}: no iteration logged" for r in runs if not r.rows]
    missing += [f"{r.folder.name}: stopped at {r.rows[-1]['episodes']} of {r.budget} episodes"
                for r in runs if r.rows and not r.finished]
    missing += problems
    with claim_folder(out, force):
        path = {key: out / name for key, name in OUTPUTS.items()}
        measured = with_centers_only(runs)
        files = [*write_table(build_rows(measured), path["table"], path["csv"]),
                 write_seeds(measured, path["seeds"])]
        logged = [r for r in runs if r.rows]
        shown = [as_task_measures(r) for r in logged]  # each task's curves measured alike
        if logged:
            files.append(plot_learning_curves(shown, path["curves"]))
            for key, metric in zip(("fig3", "fig3_return"), METRICS, strict=True):
                # the paper's Fig. 3 (discounted) and its undiscounted twin: a panel per task
                files.append(plot_learning_curves(shown, path[key], (metric,), columns=3))
        for axis in ("env_steps", "seconds"):  # the same curves on the other two axes
            drawn = [r for r in shown if has_axis(r, axis)]
            if drawn:
                files.append(plot_learning_curves(drawn, path[f"curves_{axis}"], axis=axis))
        for written in (write_costs(logged, path["costs"]),
                        write_comparisons(measured, path["comparisons"]),
                        plot_ablation(logged, path["ablation"]),
                        plot_r_squared(logged, path["r_squared"])):
            if written is not None:
                files.append(written)
        if missing:
            path["missing"].write_text("\n".join(missing) + "\n")
            files.append(path["missing"])
        for key in OUTPUTS:
            if path[key] not in files:
                path[key].unlink(missing_ok=True)
    return Report(files, missing)
