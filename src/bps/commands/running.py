"""`bps run`, `bps resume` and `bps rerun`: play a configuration to its budget, with a
progress bar."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import tyro

from bps.config import Config
from bps.errors import BPSError, ConfigError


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
    target = config.run.target_return
    if runner.was_finished:
        if target is not None and state.best_return >= target:
            print(f"{runner.folder} already finished: its best return {state.best_return:.1f} "
                  f"reached --target-return {target:g} after {state.episodes} episodes; nothing "
                  "to play (`bps show` summarizes it).")
            return
        print(f"{runner.folder} already finished at its budget of {config.run.episodes} "
              "episodes; nothing to play (`bps show` summarizes it; --episodes N with a larger "
              "N goes on from there).")
        return
    reached = f", the target {target:g} reached" if runner.reached_target else ""
    print(f"done: {state.episodes} learning episodes{reached}, best return "
          f"{state.best_return:.1f} (best discounted {state.best_objective:.4f}); run folder "
          f"{runner.folder}")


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


