"""`bps sweep`, `bps report` and `bps landscape`: grids of runs and what is drawn from them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import tyro

from bps.commands.running import _Progress
from bps.config import Config
from bps.errors import BPSError, CheckpointError, ConfigError


@dataclass(frozen=True)
class SweepArgs:
    methods: list[str]
    """Registered methods (see `bps list`) or variant files (FILE.toml)."""
    tasks: list[str]
    """Task presets or Gymnasium ids."""
    out: Path
    """The sweep folder; each run goes to OUT/METHOD-TASK-sSEED."""
    seeds: int = 5
    """How many seeds per method and task: FIRST_SEED .. FIRST_SEED + N − 1."""
    first_seed: int = 0
    """The first seed; `--first-seed 5 --seeds 5` runs seeds 5 .. 9, e.g. on a second machine
    (copy the run folders into one sweep folder afterwards: they are named by seed)."""
    parallel: int = 0
    """Runs at a time on the local pool (0: one per core)."""
    retries: int = 2
    """Retries of a failing run (it resumes from its checkpoint) before it is reported."""
    ray: bool = False
    """Run each grid point as a task on the existing Ray cluster (`ray start` on the nodes)."""
    ray_address: str | None = None
    """Address of the Ray cluster (implies --ray)."""
    progress: bool = True
    """Show a progress bar."""


def _validated(config: Config) -> Config:
    from bps.methods.registry import get_method

    return get_method(config.method).validate(config)


def _sweep(argv: list[str]) -> None:
    from bps.configure import config_from_options
    from bps.envs.evaluator import default_workers
    from bps.run.sweep import episodes_done, plan, sweep

    split = argv.index("--") if "--" in argv else len(argv)
    args = tyro.cli(SweepArgs, args=argv[:split], prog="bps sweep")
    _check_sweep_args(args)
    options = argv[split + 1 :]
    runs = plan(args.methods, args.tasks, args.seeds, args.out, args.first_seed)
    # checks every method, task and option before anything starts
    configs = {r: _validated(config_from_options(r.method, r.task, options)) for r in runs}
    budgets = {r: c.run.episodes for r, c in configs.items()}
    if any(c.run.tensorboard for c in configs.values()):
        from bps.run.tensorboard import require_tensorboard

        require_tensorboard()
    _make_sweep_folder(args.out)
    ray_init = None
    if args.ray or args.ray_address:
        ray_init = {"address": args.ray_address or "auto"}
    with _Progress(None, enabled=args.progress) as bar:
        bar.start_sweep(len(runs), sum(budgets.values()))

        def on_progress(outcomes: list) -> None:
            bar.update_sweep(episodes_done(runs), len(outcomes), sum(o.status == "failed" for o in outcomes))

        outcomes = sweep(runs, options, args.parallel or default_workers(), args.retries,
                         ray_init, on_progress)
    for o in outcomes:
        print(f"{o.status:<9} {o.run.folder}" + (f"\n          {o.error}" if o.error else ""))
    failed = [o for o in outcomes if o.status == "failed"]
    if failed:
        raise BPSError(f"{len(failed)} of {len(outcomes)} runs failed (listed above); rerun the "
                       "same command to retry them: finished runs are skipped.")


def _check_sweep_args(args: SweepArgs) -> None:
    problems = [f"--{name} must be ≥ {low}, got {value}" for name, value, low in
                (("seeds", args.seeds, 1), ("first-seed", args.first_seed, 0),
                 ("parallel", args.parallel, 0), ("retries", args.retries, 0)) if value < low]
    problems += [f"--{name} needs at least one entry" for name, values in
                 (("methods", args.methods), ("tasks", args.tasks)) if not values]
    if args.out.exists() and not args.out.is_dir():
        problems.append(f"--out {args.out} is a file; the sweep needs a folder")
    if problems:
        raise ConfigError("Invalid sweep: " + "; ".join(problems) + ". E.g. `bps sweep "
                          "--methods mpd ars --tasks swimmer --seeds 5 --out runs/sweep`.")


def _make_sweep_folder(out: Path) -> None:
    try:
        out.mkdir(parents=True, exist_ok=True)
        (out / ".write-test").write_text("")
        (out / ".write-test").unlink()
    except OSError as e:
        raise CheckpointError(f"Cannot write to the sweep folder {out}: {e.strerror}. Choose a "
                              "writable folder with --out.") from e


@dataclass(frozen=True)
class ReportArgs:
    run_dirs: tyro.conf.Positional[list[Path]]
    """Sweep folders or run folders."""
    out: Path = Path("report")
    """Where the table and figures go: a new folder, or one that an earlier report wrote."""
    force: bool = False
    """Write into --out even if `bps report` did not create it (files with the report's names
    there are replaced or removed)."""
    landscape: bool = False
    """Also draw Fig. 1 into --out (runs `bps landscape`: a short ABS on Pendulum, ~1 minute)."""


def _report(argv: list[str]) -> None:
    from bps.report import make_report

    usage = ("Usage: bps report DIR... [--out DIR]: name the sweep or run folders to report on, "
             "e.g. `bps report sweeps/main --out report` (`bps report --help` for the options).")
    if not argv:
        raise BPSError(usage)
    args = tyro.cli(ReportArgs, args=argv, prog="bps report")
    if not args.run_dirs:
        raise BPSError(usage)
    report = make_report(args.run_dirs, args.out, args.force)
    if args.landscape:
        from bps.experiments.landscape import LANDSCAPE_FILE, plot_landscape

        report.files.append(plot_landscape(args.out / LANDSCAPE_FILE))
    for path in report.files:
        print(f"wrote {path}")
    for line in report.missing:
        print(f"missing or partial: {line}")


@dataclass(frozen=True)
class LandscapeArgs:
    out: Path = Path("landscape.png")
    """The PNG to write."""
    seed: int = 0
    """Seed of the short ABS run."""


def _landscape(argv: list[str]) -> None:
    from bps.experiments.landscape import plot_landscape

    args = tyro.cli(LandscapeArgs, args=argv, prog="bps landscape")
    print(f"wrote {plot_landscape(args.out, args.seed)}")


