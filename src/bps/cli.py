"""The `bps` command line. Only this module prints."""

from __future__ import annotations

import difflib
import logging
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal

import tyro

from bps.config import Config
from bps.errors import BPSError, CheckpointError, ConfigError
from bps.run.runner import RunInterrupted
from bps.run.sweep import SweepInterrupted

USAGE = """usage: bps COMMAND ...

commands:
  run METHOD TASK [options]   run a method on a task (`bps run METHOD TASK --help` for options)
  resume RUN_DIR              continue an interrupted run with the options stored in its folder
  rerun RUN_DIR [--out DIR]   repeat a run from its folder alone, and check the numbers match
  list                        methods, tasks and presets
  show RUN_DIR                what a run folder holds: method, task, budget, best return, times
  evaluate RUN_DIR            fresh episodes of a run's final and best policy (--video FILE.mp4)
  export RUN_DIR --out FILE   the best policy as a controller: FILE.onnx, FILE.npz or FILE.json
  plot RUN_DIR...             learning curves (mean ± 68% band over seeds) as PNG
  sweep --methods ... --tasks ... --seeds N [--first-seed S] --out DIR [-- run options]
                              a grid of runs on a local pool or a Ray cluster (resumable)
  report DIR... [--out DIR]   results table (Markdown, CSV) and figures from run folders
  landscape [--out FILE]      Fig. 1: runs a short ABS on Pendulum and draws its acquisition landscape
  help [COMMAND]              this text, or a command's options

options: --version, --help. Documentation: docs/README.md in the repository.
"""


def _run(argv: list[str]) -> None:
    from bps.configure import make_config, method_of
    from bps.methods.registry import get_method
    from bps.options import parse_run_options
    from bps.protocol import split_protocol

    if argv[:1] in (["-h"], ["--help"]):
        print("usage: bps run METHOD TASK [options]\n       bps run --variant FILE.toml TASK "
              "[options]\n\nRuns METHOD on TASK (`bps list` shows them). A variant file "
              "(FILE.toml: a method and the options it changes; see benchmarks/variants/) "
              "stands in for METHOD, with or without --variant. `--protocol paper` applies the "
              "paper's GP "
              "fits and re-evaluation before the other options. "
              "`bps run METHOD TASK --help` lists the options with their defaults for "
              "that task.")
        return
    if argv[:1] == ["--variant"] or argv[:1] and argv[0].startswith("--variant="):
        file = argv[0].partition("=")[2] if "=" in argv[0] else (argv[1] if len(argv) > 1 else "")
        argv = [file, *argv[1 if "=" in argv[0] else 2:]]
        if not file.endswith(".toml"):
            raise ConfigError(f"--variant takes a variant file (FILE.toml), got {file!r}; e.g. "
                              "`bps run --variant benchmarks/variants/abs-critic-v8.toml hopper`.")
    if len(argv) < 2 or argv[0].startswith("-") or argv[1].startswith("-"):
        raise BPSError("Usage: bps run METHOD TASK [options]; e.g. `bps run mpd inverted-pendulum`."
                       " `bps list` shows the methods and tasks.")
    method, task = argv[0], argv[1]
    protocol, rest = split_protocol(argv[2:])
    default = make_config(method, task, protocol)
    config, front = parse_run_options(get_method(method_of(method)).factory(), default, rest,
                                      prog=f"bps run {method} {task}")
    _run_to_budget(config, front["resume"], front["progress"])


def _run_to_budget(config: Config, resume: bool, progress: bool) -> None:
    from bps.run.runner import Runner

    if config.run.tensorboard:
        from bps.run.tensorboard import require_tensorboard

        require_tensorboard()  # before the run folder exists
    with _Progress(config, enabled=progress) as bar:
        runner = Runner(config, resume=resume, on_record=bar.update)
        bar.start(runner.state.episodes)
        state = runner.run()
    if runner.was_finished:
        print(f"{runner.folder} already finished at its budget of {config.run.episodes} "
              "episodes; nothing to play (`bps show` summarizes it; --episodes N with a larger "
              "N goes on from there).")
        return
    print(f"done: {state.episodes} learning episodes, best return {state.best_return:.1f} "
          f"(best discounted {state.best_objective:.4f}); run folder {runner.folder}")


@dataclass(frozen=True)
class ResumeArgs:
    run_dir: Annotated[tyro.conf.Positional[Path], tyro.conf.arg(metavar="RUN_DIR")]
    """The folder of an interrupted or finished run (its config.json holds method, task and
    options)."""
    episodes: int | None = None
    """A new budget of learning episodes (default: the stored one). A finished run given more
    goes on as if it had had them from the start."""
    workers: int | None = None
    """Rollout worker processes (default: the stored number; it does not change the numbers)."""
    checkpoint_every: int | None = None
    """Checkpoint every this many iterations (default: the stored value)."""
    episode_timeout: float | None = None
    """Longest wall-clock seconds of one episode, 0: no limit (default: the stored value)."""
    trust_env_entry_point: bool = False
    """Allow the folder's environment entry point (module:attr): making it runs that code."""
    progress: bool = True
    """Show a progress bar."""


def _resume(argv: list[str]) -> None:
    from bps.run.folder import resume_config

    args = tyro.cli(ResumeArgs, args=argv, prog="bps resume")
    config = resume_config(args.run_dir, args.trust_env_entry_point, episodes=args.episodes,
                           workers=args.workers, checkpoint_every=args.checkpoint_every,
                           episode_timeout=args.episode_timeout)
    _run_to_budget(config, True, args.progress)


@dataclass(frozen=True)
class RerunArgs:
    run_dir: Annotated[tyro.conf.Positional[Path], tyro.conf.arg(metavar="RUN_DIR")]
    """The folder of a run (finished or not): its config.json is the whole recipe."""
    out: Path | None = None
    """Where the repeat goes (default: RUN_DIR-rerun; it must not exist yet)."""
    episodes: int | None = None
    """Play only this many learning episodes (default: the stored budget)."""
    workers: int | None = None
    """Rollout worker processes (default: the stored number; it does not change the numbers)."""
    trust_env_entry_point: bool = False
    """Allow the folder's environment entry point (module:attr): making it runs that code."""
    progress: bool = True
    """Show a progress bar."""


def _rerun(argv: list[str]) -> None:
    from bps.run.rerun import check, rerun_config

    args = tyro.cli(RerunArgs, args=argv, prog="bps rerun",
                    description="Repeat a run from its folder alone, then compare the records.")
    config = rerun_config(args.run_dir, args.out, args.trust_env_entry_point, args.episodes,
                          args.workers)
    target = config.run.out or args.run_dir  # rerun_config always sets it
    if target.exists():
        raise ConfigError(f"{target} exists; give --out a new folder (or remove it).")
    _run_to_budget(config, False, args.progress)
    result = check(args.run_dir, target)
    print(f"against {args.run_dir}: {result.describe()}")
    if not result.identical:
        raise SystemExit(1)


class _Progress:
    """A rich progress bar over learning episodes, with the best return and the ETA."""

    def __init__(self, config: Config | None, enabled: bool) -> None:
        self.config, self.enabled = config, enabled
        self.bar: Any = None

    def __enter__(self) -> _Progress:
        if self.enabled:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                TextColumn,
                TimeElapsedColumn,
                TimeRemainingColumn,
            )

            self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("episodes · best {task.fields[best]}"),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn())
            self.bar.__enter__()
        return self

    def start_sweep(self, runs: int, episodes: int) -> None:
        if self.bar is not None:
            self.runs = runs
            self.task = self.bar.add_task(f"sweep of {runs} runs", total=episodes, best="–")

    def update_sweep(self, episodes: int, ended: int, failed: int) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=episodes,
                            best=f"– · {ended}/{self.runs} runs ended, {failed} failed")

    def start(self, done: int) -> None:
        if self.bar is not None and self.config is not None:
            self.task = self.bar.add_task(f"{self.config.method} {self.config.task}",
                                          total=self.config.run.episodes, completed=done, best="–")

    def update(self, record: dict) -> None:
        if self.bar is not None:
            self.bar.update(self.task, completed=record["episodes"],
                            best=f"{record['best_return']:.1f} · {record['eval_episodes']} "
                                 "re-evaluation episodes")

    def __exit__(self, *exc: object) -> None:
        if self.bar is not None:
            self.bar.__exit__(None, None, None)


REFERENCE_MARK = "[reference]"


@dataclass(frozen=True)
class ListArgs:
    methods: Annotated[tyro.conf.Positional[tuple[str, ...]], tyro.conf.arg(metavar="[METHOD ...]")] = ()
    """Methods whose summaries to print whole (default: every method, each cut to one line)."""
    long: bool = False
    """Print every method's summary whole, wrapped, instead of cut to one line."""


def one_line(text: str, width: int) -> str:
    """`text` cut at a word boundary to at most `width` characters, with "…" where it was cut."""
    if len(text) <= width:
        return text
    cut = text[: width - 1].rsplit(" ", 1)[0].rstrip(" ,;:(")
    return cut + "…"


def _list(argv: list[str]) -> None:
    import shutil
    import textwrap

    from bps.configure import make_config
    from bps.envs.make import inspect_env
    from bps.methods.registry import METHODS, get_method
    from bps.presets import TASKS

    args = tyro.cli(ListArgs, args=argv, prog="bps list")
    columns = max(60, shutil.get_terminal_size((100, 24)).columns)
    specs = [get_method(name) for name in args.methods] or list(METHODS.values())
    width = max(len(spec.name) for spec in specs)
    whole = args.long or bool(args.methods)
    print("methods:")
    for spec in specs:
        summary = f"{REFERENCE_MARK} {spec.summary}" if spec.reference else spec.summary
        if whole:
            print(textwrap.fill(summary, columns, initial_indent=f"  {spec.name:<{width}} ",
                                subsequent_indent=" " * (width + 3), break_on_hyphens=False,
                                break_long_words=False))
        else:
            print(f"  {spec.name:<{width}} {one_line(summary, columns - width - 3)}")
    if any(spec.reference for spec in specs):
        print(f"  {REFERENCE_MARK}: deep RL that explores with noise, not deterministic "
              "exploration; same protocol")
    if args.methods:
        return
    if not whole:
        print("  (`bps list --long` prints the summaries whole, `bps list abs mpd` those of the "
              "methods named)")
    print("\ntasks (v4-compatible settings; add -v5 for plain Gymnasium v5, e.g. hopper-v5):")
    for name, t in TASKS.items():
        d = inspect_env(make_config("mpd", name).env).policy_dim
        print(f"  {name:<18} {t.env_id:<20} d={d:>3} γ={t.gamma} N={t.queries} "
              f"n_max={t.window} E={t.center_rollouts} budget={t.episodes}")
    print("\nany other Gymnasium id with Box spaces works too (e.g. `bps run mpd Pendulum-v1`),"
          "\nwith Hopper's settings; set --env.reward-scale to the size of its returns.")


@dataclass(frozen=True)
class EvaluateArgs:
    run_dir: tyro.conf.Positional[Path]
    """A run folder written by `bps run`."""
    episodes: int = 10
    """Fresh episodes per policy."""
    seed: int = 0
    """Seed of the evaluation episodes (a stream separate from learning and its evaluations)."""
    workers: int = 0
    """Worker processes (0: one per core)."""
    video: Path | None = None
    """Instead of the statistics, write a video of one episode to this .mp4 (rendered headless;
    needs the extra: pip install -e '.[video]')."""
    policy: Literal["best", "final"] = "best"
    """The policy of the video: the best one found (highest fresh-episode return) or the last
    center."""
    video_steps: int | None = None
    """Stop the video's episode after this many steps (default: play it to its end)."""
    fps: int = 30
    """Frames per second of the video (every k-th step is drawn, so that it plays in real time)."""
    width: int = 320
    """Width of the video in pixels."""
    height: int = 240
    """Height of the video in pixels."""
    trust_env_entry_point: bool = False
    """Make the environment even if the folder names it by a code entry point (module:attr)."""


def _evaluate(argv: list[str]) -> None:
    from bps.run.deploy import evaluate_run

    args = tyro.cli(EvaluateArgs, args=argv, prog="bps evaluate")
    if args.video is not None:
        _video(args)
        return
    results = evaluate_run(args.run_dir, args.episodes, args.seed, args.workers,
                           args.trust_env_entry_point)
    for name, stats in results.items():
        print(f"{name:<6} return {stats.mean_return:9.2f} ± {stats.std_return:7.2f}   "
              f"discounted {stats.mean_objective:.4f}   length {stats.mean_length:6.1f}   "
              f"({stats.episodes} episodes)")


def _video(args: EvaluateArgs) -> None:
    from bps.run.load import load_run
    from bps.run.video import VideoSettings, record_video

    assert args.video is not None
    if args.video_steps is not None and args.video_steps < 1:
        raise BPSError(f"--video-steps must be ≥ 1, got {args.video_steps}.")
    run = load_run(args.run_dir, args.policy, args.trust_env_entry_point)
    result = record_video(run, args.video, VideoSettings(args.fps, args.width, args.height,
                                                         args.video_steps, args.seed))
    print(f"wrote {result.path}: {result.frames} frames of {result.steps} steps of the "
          f"{args.policy} policy, return {result.ret:.1f}")


@dataclass(frozen=True)
class ShowArgs:
    run_dir: tyro.conf.Positional[Path]
    """A run folder written by `bps run`."""


def _show(argv: list[str]) -> None:
    from bps.run.summary import describe, summarize_run

    args = tyro.cli(ShowArgs, args=argv, prog="bps show")
    print("\n".join(describe(summarize_run(args.run_dir))))


@dataclass(frozen=True)
class PlotArgs:
    run_dirs: tyro.conf.Positional[list[Path]]
    """Run folders, or folders that contain them."""
    out: Path = Path("curves.png")
    """The PNG to write."""
    axis: Literal["episodes", "env_steps", "seconds"] = "episodes"
    """The x-axis: learning episodes, their environment steps, or wall-clock seconds."""


def _plot(argv: list[str]) -> None:
    from bps.report.curves import find_runs, plot_learning_curves

    args = tyro.cli(PlotArgs, args=argv, prog="bps plot")
    path = plot_learning_curves(find_runs(args.run_dirs), args.out, axis=args.axis)
    print(f"wrote {path}")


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


def _help(argv: list[str]) -> None:
    if argv and argv[0] in COMMANDS and argv[0] != "help":
        COMMANDS[argv[0]]([*argv[1:], "--help"])
        return
    if argv:
        raise BPSError(_unknown(argv[0]))
    print(USAGE, end="")


def _export(argv: list[str]) -> None:
    from bps.run.export import export_command

    print(export_command(argv))


COMMANDS: dict[str, Callable[[list[str]], None]] = {
    "run": _run, "resume": _resume, "rerun": _rerun, "list": _list, "show": _show,
    "evaluate": _evaluate, "export": _export, "plot": _plot, "sweep": _sweep, "report": _report,
    "landscape": _landscape, "help": _help}


ALIASES = {"train": "run", "fit": "run", "eval": "evaluate", "test": "evaluate", "video": "evaluate",
           "deploy": "export", "save": "export", "onnx": "export",
           "info": "show", "status": "show", "summary": "show", "ls": "list", "curves": "plot",
           "table": "report"}
"""Words that other tools use for BPS's commands: only for the did-you-mean of an unknown one."""


def _unknown(command: str) -> str:
    close = difflib.get_close_matches(command, [*COMMANDS, *ALIASES], n=1)
    hint = f" Did you mean '{ALIASES.get(close[0], close[0])}'?" if close else ""
    return (f"Unknown command {command!r}.{hint} The commands are {', '.join(COMMANDS)} "
            "(`bps --help` describes them).")


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    if not argv or argv[0] in ("-h", "--help"):
        print(USAGE, end="")
        return 0
    if argv[0] in ("-V", "--version"):
        from bps import __version__

        print(f"bps {__version__}")
        return 0
    if argv[0] not in COMMANDS:
        print(f"error: {_unknown(argv[0])}", file=sys.stderr)
        return 2
    try:
        COMMANDS[argv[0]](argv[1:])
    except (SweepInterrupted, RunInterrupted) as e:
        print(str(e), file=sys.stderr)
        return 130
    except BPSError as e:
        print(f"error: {e}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the output was piped into `head` or the like: nothing to say
        sys.stderr.close()
        return 0
    except OSError as e:  # a path the user named: missing, read-only, a file for a folder
        where = f" {e.filename}" if e.filename else ""
        print(f"error: cannot use{where}: {e.strerror or e}. Check that the path exists, is of "
              "the kind asked for (file or folder) and that you may write there; or choose "
              "another path.", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":
    sys.exit(main())

