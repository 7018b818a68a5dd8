"""Run-folder files: config.json (with package versions), metrics.jsonl, policies."""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import logging
import math
import os
import platform
import shlex
import statistics
import subprocess
import types
import typing
from importlib import metadata
from pathlib import Path
from typing import Any, NamedTuple

from bps.config import ARSConfig, BOConfig, Config, EnvConfig, RunConfig, to_jsonable
from bps.errors import BPSError, CheckpointError, ConfigError
from bps.option_ranges import check_fields
from bps.policies.saved import Policy, load_policy
from bps.removed_options import check_repeatable
from bps.run import files

log = logging.getLogger(__name__)

CONFIG_FILE, METRICS_FILE = "config.json", "metrics.jsonl"
FINAL_POLICY, BEST_POLICY = "final_policy.npz", "best_policy.npz"
INIT_POLICY = "init_policy.npz"
"""The run folder's copy of the policy it started from (`--init-policy`)."""
CHECKPOINT_FILE = "checkpoint.zip"
PICKLED_CHECKPOINT_FILE = "checkpoint.pkl"
"""The checkpoint of format 1 (a pickle), which BPS up to 0.1.0 wrote."""
TENSORBOARD_DIR = "tensorboard"
RUN_FILES = (CONFIG_FILE, METRICS_FILE, CHECKPOINT_FILE, PICKLED_CHECKPOINT_FILE, FINAL_POLICY,
             BEST_POLICY, INIT_POLICY)
CONFIG_LIMIT = 16 * files.MiB
METRICS_LIMIT = 1024 * files.MiB
POLICY_LIMIT = 64 * files.MiB
"""The most bytes BPS reads of each file (far above what a run writes)."""


def resume_command(folder: Path) -> str:
    """The shell command that continues the run in `folder` (`bps resume`), with
    `--trust-env-entry-point` where its environment needs it (an entry point, or keyword
    arguments that name files): the folder is the user's own, which they just ran."""
    command = f"bps resume {shlex.quote(str(folder))}"
    try:
        env = json.loads(files.read_text(folder / CONFIG_FILE, CONFIG_LIMIT))["config"]["env"]
        from bps.envs.make import is_entry_point, names_a_file

        if is_entry_point(env["env_id"]) or any(
                names_a_file(k, v) for k, v in env.get("env_kwargs", {}).items()):
            command += " --trust-env-entry-point"
    except (OSError, BPSError, ValueError, KeyError, TypeError, AttributeError):
        pass  # no readable configuration: the plain command, whose own checks will say why
    return command


def check_files(folder: Path) -> None:
    """RunFileError if one of the run folder's files is not a regular file (or its tensorboard
    folder not a folder): a link, a FIFO or a device, which no command reads or writes."""
    for name in RUN_FILES:
        files.check_regular(folder / name)
    files.check_folder(folder / TENSORBOARD_DIR)


def is_finished(folder: Path) -> bool:
    """The run in `folder` reached its budget (it wrote its final policy)."""
    return files.check_regular(folder / FINAL_POLICY)


def read_policy(path: Path) -> tuple[Policy, dict[str, str]]:
    """The policy file `path` (a regular file, of at most POLICY_LIMIT bytes; either kind) and
    its metadata."""
    return load_policy(path, files.read_bytes(path, POLICY_LIMIT))


def write_policy(path: Path, policy: Policy, **metadata: str) -> None:
    with files.writing(path), files.replace_with(path) as f:
        policy.save(f, **metadata)


PACKAGES = ("bps", "torch", "gymnasium", "mujoco", "gpytorch", "botorch", "numpy", "scipy",
            "stable-baselines3")


def package_versions() -> dict[str, str]:
    versions = {"python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "not installed"
    return versions


@functools.cache
def source_revision() -> dict[str, Any]:
    """The git commit of the BPS source that runs, and whether it had uncommitted changes
    (None where BPS is not run from a git checkout, e.g. from a wheel)."""
    source = Path(__file__).resolve().parent
    try:
        def git(*args: str) -> str:
            return subprocess.run(["git", "-C", str(source), *args], capture_output=True,
                                  text=True, timeout=10, check=True).stdout.strip()

        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no", "--", "."))
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}
    return {"commit": commit, "dirty": dirty}


def write_config(folder: Path, config: Config) -> None:
    payload = {"config": to_jsonable(config), "versions": package_versions(),
               "source": source_revision()}
    with files.writing(folder / CONFIG_FILE):
        files.write_text(folder / CONFIG_FILE, json.dumps(payload, indent=2) + "\n")


def _section(cls: type, values: dict[str, Any]) -> Any:
    hints = typing.get_type_hints(cls)
    kwargs = {}
    for f in dataclasses.fields(cls):
        if f.name not in values:
            continue
        v, hint = values[f.name], hints[f.name]
        if typing.get_origin(hint) is tuple:
            v = tuple(v)
        elif hint == Path | None or (isinstance(hint, types.UnionType) and Path in hint.__args__):
            v = None if v is None else Path(v)
        kwargs[f.name] = v
    return cls(**kwargs)


def read_config(folder: Path, to_repeat: bool = False) -> Config:
    """The configuration stored in a run folder (not validated: an old folder may predate a
    check; callers that run it validate it). Options this BPS no longer has are dropped; with
    `to_repeat` (the run is to go on or be played again), one set to another value than its
    default is refused (ConfigError, `bps.removed_options`)."""
    path = folder / CONFIG_FILE
    if not folder.is_dir():
        raise CheckpointError(
            f"{folder} {'is a file' if folder.exists() else 'does not exist'}; expected a run "
            "folder written by `bps run` (with config.json and metrics.jsonl).")
    try:
        payload = json.loads(files.read_text(path, CONFIG_LIMIT))
        config = config_from_json(payload["config"])
    except (OSError, KeyError, TypeError, ValueError, AttributeError) as e:
        why = str(e) if isinstance(e, BPSError) else f"{type(e).__name__}: {e}"
        raise CheckpointError(
            f"{folder} is not a readable BPS run folder ({path}: {why}). Expected the folder "
            "that `bps run` wrote, with config.json and metrics.jsonl.") from e
    if to_repeat:
        check_repeatable(payload, path)
    return config


def config_from_json(d: dict[str, Any]) -> Config:
    """The Config whose `to_jsonable` is `d`, each field of the type and in the range that the
    command line admits (`bps.option_ranges`); KeyError, TypeError or ValueError (a ConfigError
    naming the fields) if it is not one. A choice this version does not know (an option value
    of another version's) is read, so that a report can show that run, and refused when the
    configuration is run (`Config.validate`)."""
    for key in ("method", "task"):
        if not isinstance(d[key], str):
            raise TypeError(f"{key} must be a name, got {d[key]!r}")
    variant = d.get("variant")
    if not isinstance(variant, str | None):
        raise TypeError(f"variant must be a name or null, got {variant!r}")
    config = Config(method=d["method"], task=d["task"], variant=variant,
                    env=_section(EnvConfig, d["env"]), bo=_section(BOConfig, d["bo"]),
                    ars=_section(ARSConfig, d["ars"]), run=_section(RunConfig, d["run"]),
                    **_extra_sections(d))
    config, problems = check_fields(config, choices=False)
    if problems:
        raise ConfigError("; ".join(problems))
    return config  # type: ignore[no-any-return]


def is_run_folder(folder: Path) -> bool:
    """`folder` holds a config.json written by BPS (not some other tool's file of that name);
    a config.json that is a link, a FIFO or a device is refused (CheckpointError)."""
    try:
        d = json.loads(files.read_text(folder / CONFIG_FILE, CONFIG_LIMIT))
    except (OSError, ValueError):
        return False
    c = d.get("config") if isinstance(d, dict) else None
    return isinstance(c, dict) and {"method", "task", "env", "run"} <= c.keys()


def find_run_folders(path: Path) -> list[Path]:
    """BPS run folders at or below `path` (any depth), sorted; foreign config.json files (other
    tools', a dataset's) are skipped with a debug message rather than aborting the search."""
    folders = []
    for folder in sorted({p.parent for p in path.rglob(CONFIG_FILE)}):
        if is_run_folder(folder):
            folders.append(folder)
        else:
            log.debug("skipping %s: its %s was not written by BPS", folder, CONFIG_FILE)
    return folders


def _extra_sections(d: dict[str, Any]) -> dict[str, Any]:
    """Sections of Config beyond the base ones (added by later methods)."""
    base = {"method", "task", "variant", "env", "bo", "ars", "run"}
    hints = typing.get_type_hints(Config)
    return {k: _section(hints[k], v) for k, v in d.items() if k not in base and k in hints}


class Metrics(NamedTuple):
    rows: list[dict[str, Any]]
    problems: list[str]
    """One line per line of metrics.jsonl that is not a JSON object (it was skipped)."""


def read_metrics_checked(folder: Path) -> Metrics:
    """The records of metrics.jsonl, and the lines that could not be read (named, not hidden)."""
    path = folder / METRICS_FILE
    if not files.check_regular(path):
        return Metrics([], [])
    rows, problems = [], []
    text = files.read_bytes(path, METRICS_LIMIT).decode("utf-8", errors="replace")
    for number, line in enumerate(text.splitlines(), start=1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as e:
            row = e
        if isinstance(row, dict):
            rows.append(row)
        else:  # a line cut by a crash (the last one), or a damaged file
            problems.append(f"{path} line {number} is not a JSON object ({str(row)[:60]}); skipped")
    return Metrics(rows, problems)


def read_metrics(folder: Path) -> list[dict[str, Any]]:
    """The records of metrics.jsonl; unreadable lines are skipped with a logged warning."""
    metrics = read_metrics_checked(folder)
    for problem in metrics.problems:
        log.warning(problem)
    return metrics.rows


FIRST_SCORED_ITERATION = 3
"""The critics' R² is summarized from this iteration on: the windows before it hold
mostly the random initial design."""


def late_median(rows: list[dict[str, Any]], key: str,
                first: int = FIRST_SCORED_ITERATION) -> float:
    """The median of `key` over the records of iterations ≥ `first` that logged a finite value
    of it; NaN where none did."""
    values = [r[key] for r in rows
              if r.get("iteration", -1) >= first and key in r and math.isfinite(r[key])]
    return float(statistics.median(values)) if values else float("nan")


class MetricsPrefix(NamedTuple):
    """The first `bytes` bytes of metrics.jsonl, `records` records whose sha256 is `sha256`: what
    the file held when a checkpoint was written."""

    records: int
    bytes: int
    sha256: str


def check_metrics_prefix(folder: Path, prefix: MetricsPrefix) -> bytes:
    """The bytes of the folder's metrics.jsonl, checked to begin with `prefix`; CheckpointError
    (the run cannot go on from this folder) if they do not."""
    path = folder / METRICS_FILE
    present = files.check_regular(path)
    data = files.read_bytes(path, METRICS_LIMIT) if present else b""
    if len(data) >= prefix.bytes and hashlib.sha256(data[:prefix.bytes]).hexdigest() == prefix.sha256:
        return data
    if not present:
        found = "is missing"
    elif not data:
        found = "is empty"
    elif len(data) < prefix.bytes:
        found = f"holds only {len(data)} bytes (cut inside those records)"
    else:
        found = f"holds {len(data)} bytes whose first {prefix.bytes} differ from them (edited)"
    raise CheckpointError(
        f"{path} {found}; the checkpoint was written after its first {prefix.records} records "
        f"({prefix.bytes} bytes), which a resumed run continues. The run cannot be continued "
        "from this folder: put back the metrics.jsonl it wrote, or start the run again in a new "
        "folder (--out).")


class MetricsWriter:
    """Appends one JSON object per iteration to metrics.jsonl, and knows the prefix the file
    holds (`prefix()`). A resumed run's writer starts from the checkpoint's `prefix`: the file
    must begin with it, and is cut to it (a record written after the checkpoint, or cut by a
    crash, goes; the resumed run writes it again)."""

    def __init__(self, folder: Path, prefix: MetricsPrefix | None = None) -> None:
        self.path = folder / METRICS_FILE
        self._hash = hashlib.sha256()
        if prefix is None:
            files.write_bytes(self.path, b"")
            self.records, self.bytes = 0, 0
            return
        data = check_metrics_prefix(folder, prefix)
        if len(data) > prefix.bytes:
            with files.open_update(self.path) as f:
                f.truncate(prefix.bytes)
        elif not files.check_regular(self.path):
            files.write_bytes(self.path, b"")
        self._hash.update(data[:prefix.bytes])
        self.records, self.bytes = prefix.records, prefix.bytes

    def write(self, record: dict[str, Any]) -> None:
        line = (json.dumps(record) + "\n").encode()
        with files.writing(self.path), files.open_append(self.path) as f:
            f.write(line)
        self._hash.update(line)
        self.records += 1
        self.bytes += len(line)

    def prefix(self) -> MetricsPrefix:
        """What the file holds now (after `sync`, on disk)."""
        return MetricsPrefix(self.records, self.bytes, self._hash.hexdigest())

    def sync(self) -> None:
        """Flush the file to disk, so that a checkpoint never names records the disk lost."""
        with files.writing(self.path), files.open_append(self.path, create=False) as f:
            os.fsync(f.fileno())
