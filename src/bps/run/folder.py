"""The run folder around a run: creating it, locking it, and the checks that let a run go on
from it (`--resume`): the checkpoint's configuration is the folder's config.json and the
given options', and metrics.jsonl begins with the records the checkpoint follows."""

from __future__ import annotations

import dataclasses
import fcntl
import shutil
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

from bps.config import Config, differences
from bps.envs.make import require_trusted_env
from bps.errors import CheckpointError, ConfigError
from bps.methods.base import Method
from bps.run import files
from bps.run.checkpoint import CHECKPOINT_FILE, has_checkpoint, read_checkpoint
from bps.run.records import (
    CONFIG_FILE,
    MetricsPrefix,
    check_metrics_prefix,
    is_finished,
    read_config,
    resume_command,
)
from bps.run.run_state import RunState

LOCK_FILE = ".lock"
RESUMABLE_CHANGES = {"episodes", "workers", "out", "checkpoint_every", "tensorboard",
                     "episode_timeout"}
"""RunConfig fields that may differ on --resume (they do not change the numbers)."""
RESUMABLE_FIELDS = tuple(f"run.{name}" for name in sorted(RESUMABLE_CHANGES))


def default_out(config: Config) -> Path:
    return Path("runs") / f"{config.label}-{config.task}-s{config.run.seed}"


def check_new_folder(folder: Path) -> None:
    """A new run may go into `folder`: it is absent, or an empty folder (nothing is created)."""
    if folder.exists() and not folder.is_dir():
        raise CheckpointError(
            f"The run folder {folder} is a file, not a folder. Choose a folder (new or empty) "
            "with --out.")
    if folder.is_dir() and any(folder.iterdir()):
        if not has_checkpoint(folder):
            raise CheckpointError(
                f"The run folder {folder} already holds files but no checkpoint, so no run can "
                "continue there. Choose another folder with --out, or remove this one "
                f"(`rm -r {folder}`) to start the run there again.")
        raise CheckpointError(
            f"The run folder {folder} already holds files. Continue that run with "
            f"`{resume_command(folder)}`, or choose another folder with --out.")


def prepare_folder(folder: Path) -> bool:
    """Create the folder of a new run and check that it is writable; True if this call made it."""
    check_new_folder(folder)
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        files.write_bytes(probe, b"")
        probe.unlink()
    except OSError as e:
        if created:
            shutil.rmtree(folder, ignore_errors=True)
        raise CheckpointError(f"Cannot write to the run folder {folder}: {e.strerror}. Choose a "
                              "writable folder with --out.") from e
    return created


def remove_new_run(folder: Path, created: bool) -> None:
    """Undo a new run that stopped before its folder became resumable."""
    if created:
        shutil.rmtree(folder, ignore_errors=True)
        return
    for child in folder.iterdir():  # the folder was empty before this run
        if child.is_dir() and not child.is_symlink():
            shutil.rmtree(child, ignore_errors=True)
        else:
            child.unlink(missing_ok=True)


def is_resumable(folder: Path) -> bool:
    """The folder holds what `bps resume` needs: the stored options and a checkpoint."""
    return files.check_regular(folder / CONFIG_FILE) and files.check_regular(
        folder / CHECKPOINT_FILE)


@contextmanager
def run_lock(folder: Path) -> Iterator[None]:
    """One process at a time per run folder: two writers would interleave metrics.jsonl."""
    with files.open_append(folder / LOCK_FILE) as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            raise CheckpointError(
                f"The run folder {folder} is in use by another BPS process. Wait for it to "
                "finish (or stop it), or use another --out.") from e
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def check_resume_config(stored: Config, given: Config) -> Config:
    """The stored configuration with `given`'s RESUMABLE_CHANGES; ConfigError if `given` differs
    from it in anything else."""
    diffs = differences(stored, given, ignore=RESUMABLE_FIELDS)
    if diffs:
        raise ConfigError(
            f"--resume with options that differ from the stored run: {'; '.join(diffs)} (stored "
            "vs given). A resumed run must use the options it started with (only "
            f"{', '.join(RESUMABLE_FIELDS)} may change); `bps resume RUN_DIR` reads them from "
            "the folder, so there is nothing to retype.")
    return stored.replace(run=dataclasses.replace(
        stored.run, **{name: getattr(given.run, name) for name in RESUMABLE_CHANGES}))


def check_folder_config(folder: Path, saved: Config, stored: Config) -> None:
    """The folder's config.json (`stored`) is the run the checkpoint saved (`saved`), apart from
    RESUMABLE_CHANGES."""
    diffs = differences(saved, stored, ignore=RESUMABLE_FIELDS)
    if diffs:
        raise CheckpointError(
            f"{folder / CONFIG_FILE} is not the configuration the run's checkpoint was written "
            f"with: {'; '.join(diffs)} (checkpoint vs config.json). It was edited after the run "
            "started, and a run continues only with the options it started with: put back the "
            "original config.json, or start a new run with the new options in another folder.")


class Resumed(NamedTuple):
    """What a run goes on from."""

    config: Config
    """The stored configuration, with the given RESUMABLE_CHANGES."""
    state: RunState
    metrics: MetricsPrefix
    """The records of metrics.jsonl that the checkpoint follows (the rest is cut)."""
    extends: bool
    """A finished run given more episodes: it goes on."""
    was_finished: bool
    """A finished run resumed at its budget: nothing to play."""


def open_resumed(folder: Path, given: Config, build: Callable[[Config], Method]) -> Resumed:
    """The run in `folder`, checked to go on with the options `given`: its checkpoint, the
    folder's config.json and `given` agree (apart from RESUMABLE_CHANGES), and metrics.jsonl
    holds the checkpoint's records. `build` makes the method, which takes the saved state."""
    if not folder.is_dir() or not has_checkpoint(folder):
        where = ("it does not exist" if not folder.exists() else
                 "it is empty" if folder.is_dir() and not any(folder.iterdir()) else
                 "it holds files but no checkpoint")
        fix = ("Start the run without --resume." if where != "it holds files but no checkpoint"
               else f"Start the run again in another folder (--out), or remove this one "
                    f"(`rm -r {folder}`) and start it there.")
        raise CheckpointError(f"Cannot resume {folder}: {where}, so there is nothing to "
                              f"continue. {fix}")
    stored = read_config(folder, to_repeat=True)
    checkpoint = read_checkpoint(folder)
    check_folder_config(folder, checkpoint.config, stored)
    config = check_resume_config(stored, given)
    check_metrics_prefix(folder, checkpoint.metrics)
    method = build(config)
    state = checkpoint.restore(lambda tree: RunState.from_state_dict(
        tree, method, checkpoint.metrics.records))
    extends, was_finished = _check_budget(folder, state, stored.run.episodes, config.run.episodes)
    return Resumed(config, state, checkpoint.metrics, extends, was_finished)


def _check_budget(folder: Path, s: RunState, stored: int, given: int) -> tuple[bool, bool]:
    """A resumed run's budget: any that is not below the episodes played; (extends,
    was_finished). A finished run given more episodes goes on as if it had had them from the
    start: it ended before drawing the request its budget could not pay for (the checkpoint is
    from before its last, partial iteration was closed). Runs that an older BPS finished, and
    runs of methods that cannot tell a request's cost before drawing it, drew it already: they
    keep their budget."""
    if given < s.episodes:
        raise ConfigError(
            f"--episodes {given} is below the {s.episodes} learning episodes the run in "
            f"{folder} has played; give at least {s.episodes} (its budget was {stored}).")
    if s.finished and given != stored:
        raise ConfigError(
            f"The run in {folder} already finished at its budget of {stored} episodes after "
            "drawing a request it could not play (an older BPS, or a method that cannot tell a "
            "request's cost before drawing it), so it cannot be given another budget. Start a "
            f"new run with --episodes {given} in another --out folder: the same seed replays "
            "the same first episodes.")
    finished = is_finished(folder)
    extends = finished and given > stored
    if finished and not extends:
        s.finished = True  # reached this budget already: nothing to play
    return extends, finished and not extends


def resume_config(folder: Path, trust_env_entry_point: bool = False,
                  **run_changes: Any) -> Config:
    """The stored configuration of the run in `folder`, with `run_changes` (only
    RESUMABLE_CHANGES; None keeps the stored value). Its environment entry point or the files
    its keyword arguments name, if any, must be trusted: they come from the folder, not from
    the user."""
    unknown = set(run_changes) - RESUMABLE_CHANGES
    if unknown:
        raise ConfigError(f"A resumed run can change only {sorted(RESUMABLE_CHANGES)}, not "
                          f"{sorted(unknown)}; start a new run to change the others.")
    stored = read_config(folder, to_repeat=True)
    require_trusted_env(stored.env, folder, trust_env_entry_point)
    changes = {k: v for k, v in run_changes.items() if v is not None}
    return stored.replace(run=dataclasses.replace(stored.run, **{**changes, "out": folder}))
