"""`bps list`, `bps show`, `bps evaluate`, `bps plot` and `bps export`: what is registered,
and what a run folder holds."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Literal

import tyro

from bps.errors import BPSError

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
    run_dirs: tyro.conf.Positional[list[Path]] = field(default_factory=lambda: [Path(".")])
    """Run folders, or folders that contain them (default: this folder)."""
    out: Path = Path("curves.png")
    """The PNG to write; a folder gets curves.png inside it, a name without a suffix gets .png."""
    axis: Literal["episodes", "env_steps", "seconds"] = "episodes"
    """The x-axis: learning episodes, their environment steps, or wall-clock seconds."""


def _plot(argv: list[str]) -> None:
    from bps.report.curves import find_runs, plot_learning_curves

    args = tyro.cli(PlotArgs, args=argv, prog="bps plot")
    out = args.out / "curves.png" if args.out.is_dir() else args.out
    if out.suffix.lower() != ".png":
        out = out.with_name(out.name + ".png")  # what matplotlib would write, said up front
    path = plot_learning_curves(find_runs(args.run_dirs), out, axis=args.axis)
    print(f"wrote {path}")



def _export(argv: list[str]) -> None:
    from bps.run.export import export_command

    print(export_command(argv))


