"""Checkpoints as data: one zip file that holds JSON and `.npy` arrays, and no code.

`checkpoint.zip` (stored, not compressed) holds `state.json`: the format number, the BPS version
that wrote it, the run's configuration (as config.json writes it) and its sha256, the prefix of
metrics.jsonl it was written after, and the tree of state dicts (`bps.run.encoding`); the arrays
it names are `arrays/N.npy` members, read with pickles disabled. It is written to a temporary
file in the folder, synced, and renamed over the last one, so a crash never leaves half of one;
it is read only if it is a regular file (`bps.run.files`).
Loading builds the method from the stored configuration and gives it its state
(`load_state_dict`), so nothing in the file is ever executed.
"""

from __future__ import annotations

import hashlib
import json
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any, NamedTuple, TypeVar

from bps.archives import READ_ERRORS, damage
from bps.config import Config, to_jsonable
from bps.errors import CheckpointError
from bps.run import files
from bps.run.encoding import decode, encode
from bps.run.records import (
    CHECKPOINT_FILE,
    PICKLED_CHECKPOINT_FILE,
    MetricsPrefix,
    config_from_json,
)
from bps.run.run_state import RunState

LAST_PICKLING_VERSION = "0.1.0"
FORMAT = 4
"""The layout of the state tree this BPS writes and reads: 2 kept the local-BO window as
parallel lists and the take-back's centers in the method; 3 keeps the window as points and
the take-back as one component; 4 drops ABS's per-critic reset ages (the removed
--abs.reset-grace)."""
STATE_MEMBER = "state.json"
_DATE = (1980, 1, 1, 0, 0, 0)  # members carry no time: the same state gives the same bytes
CHECKPOINT_LIMIT = 16 * 1024 * files.MiB
"""The most bytes BPS reads of a checkpoint (a million-transition replay buffer takes ~0.3 GB)."""

T = TypeVar("T")


def bps_version() -> str:
    from bps import __version__

    return __version__


def config_digest(config: Config) -> str:
    """The sha256 of the configuration's canonical JSON (sorted keys, no spaces)."""
    return json_digest(to_jsonable(config))


def json_digest(value: Any) -> str:
    """The sha256 of the canonical JSON text of `value` (sorted keys, no spaces)."""
    text = json.dumps(value, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


class Checkpoint(NamedTuple):
    """A checkpoint as read: who wrote it, the run's configuration, the metrics.jsonl prefix it
    was written after, and its state tree (`state`, plain values for `load_state_dict`)."""

    path: Path
    version: str
    format: int
    config: Config
    metrics: MetricsPrefix
    state: Any

    def restore(self, build: Callable[[Any], T]) -> T:
        """`build(state)`, with any mismatch between the state and this BPS's classes raised as a
        CheckpointError that names the version that wrote the file."""
        try:
            return build(self.state)
        except CheckpointError as e:
            detail = str(e)
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError) as e:
            detail = f"{type(e).__name__}: {e}"
        raise CheckpointError(
            f"{self.path} was written by BPS {self.version} (checkpoint format {self.format}) "
            f"and its state does not fit this BPS {bps_version()}: {detail}. Resume the run "
            f"with BPS {self.version}, or start it again.")


def save_checkpoint(folder: Path, config: Config, metrics: MetricsPrefix, state: Any) -> None:
    """Write `state` (a tree of state dicts) with `config` and the `metrics` prefix."""
    tree, arrays = encode(state)
    head = {"format": FORMAT, "bps": bps_version(), "config": to_jsonable(config),
            "config_sha256": config_digest(config), "metrics": metrics._asdict(), "state": tree}
    path = folder / CHECKPOINT_FILE
    with files.writing(path), files.replace_with(path, sync=True) as f, \
            zipfile.ZipFile(f, "w", zipfile.ZIP_STORED) as z:
        z.writestr(zipfile.ZipInfo(STATE_MEMBER, _DATE), json.dumps(head))
        for name, data in arrays.items():
            z.writestr(zipfile.ZipInfo(name, _DATE), data)


def has_checkpoint(folder: Path) -> bool:
    """The folder holds a checkpoint, of this format or a pickled one of an older BPS (either
    must be a regular file: a link or a FIFO there is refused)."""
    return files.check_regular(folder / CHECKPOINT_FILE) \
        or files.check_regular(folder / PICKLED_CHECKPOINT_FILE)


def _pickled(path: Path) -> CheckpointError:
    return CheckpointError(
        f"{path} is a checkpoint written by an older BPS (checkpoint format 1, a pickle), which "
        f"this BPS {bps_version()} (format {FORMAT}) does not read. Resume the run with bps "
        f"{LAST_PICKLING_VERSION} (`pip install bps=={LAST_PICKLING_VERSION}`), or start it "
        "again.")


def read_checkpoint(path: Path) -> Checkpoint:
    """The checkpoint in the run folder `path` (or the checkpoint file `path`).

    CheckpointError if there is none, if it is a pickled one of an older BPS, damaged, not a
    BPS checkpoint, or of another format."""
    if path.is_dir():
        if not files.check_regular(path / CHECKPOINT_FILE):
            if files.check_regular(path / PICKLED_CHECKPOINT_FILE):
                raise _pickled(path / PICKLED_CHECKPOINT_FILE)
            raise CheckpointError(
                f"No checkpoint in {path}: nothing to resume. Start the run without --resume "
                "(or point at the folder of an interrupted run).")
        path = path / CHECKPOINT_FILE
    try:
        with files.open_for_reading(path, CHECKPOINT_LIMIT) as f:
            if f.read(1) == b"\x80":  # a pickle's protocol opcode
                raise _pickled(path)
            f.seek(0)
            state = _read_zip(path, f)
    except CheckpointError:
        raise
    except (*READ_ERRORS, KeyError, UnicodeDecodeError, RecursionError) as e:
        raise _damaged(path, f"{type(e).__name__}: {e}") from e
    return state


def _damaged(path: Path, detail: str) -> CheckpointError:
    return CheckpointError(
        f"The checkpoint {path} is damaged and cannot be read ({detail}); it was probably cut "
        "by a crash or a full disk. Delete the run folder and start again, or use another "
        "--out.")


def _read_zip(path: Path, f: Any) -> Checkpoint:
    """The checkpoint in the open zip file `f` (the file `path`)."""
    with zipfile.ZipFile(f) as z:
        for info in z.infolist():
            if info.compress_type != zipfile.ZIP_STORED:
                raise CheckpointError(
                    f"{path} holds the compressed member {info.filename}, but BPS writes its "
                    "checkpoints uncompressed, so it was not written by BPS. Delete it and "
                    "start the run again.")
        if STATE_MEMBER not in z.namelist():
            f.seek(0)
            found = damage(f.read())
            if found is not None:  # a garbled name in the zip's directory
                raise _damaged(path, found)
            raise CheckpointError(
                f"{path} is a zip file but not a BPS checkpoint: it holds no {STATE_MEMBER}. "
                "Point at a folder written by `bps run`, or delete this file and start the run "
                "again.")
        checkpoint = _checked(path, json.loads(z.read(STATE_MEMBER)))
        state = checkpoint.restore(lambda tree: decode(tree, z.read))
    return checkpoint._replace(state=state)


def _checked(path: Path, head: Any) -> Checkpoint:
    """The checkpoint `head` (state.json) describes, its state not yet decoded."""
    if not isinstance(head, dict) or not {"format", "bps"} <= head.keys():
        raise CheckpointError(
            f"{path} is a zip file but not a BPS checkpoint: its {STATE_MEMBER} has no format "
            "number and BPS version. Point at a folder written by `bps run`, or delete this file "
            "and start the run again.")
    version, number = head["bps"], head["format"]
    if number != FORMAT:
        raise CheckpointError(
            f"{path} was written by BPS {version} in checkpoint format {number!r}; this BPS "
            f"{bps_version()} reads format {FORMAT}. Resume the run with BPS {version}, or start "
            "it again.")
    expected = {"format", "bps", "config", "config_sha256", "metrics", "state"}
    try:
        if set(head) != expected:
            raise CheckpointError(f"{STATE_MEMBER} has the keys {sorted(head)}, expected "
                                  f"{sorted(expected)}")
        config = config_from_json(head["config"])
        # the configuration as written: a field added since reads as its default
        if json_digest(head["config"]) != head["config_sha256"]:
            raise CheckpointError(f"its configuration does not match its sha256 "
                                  f"{head['config_sha256']!r} (edited)")
        metrics = MetricsPrefix(**head["metrics"])
        counts = (metrics.records, metrics.bytes)
        if not (all(isinstance(n, int) and not isinstance(n, bool) and n >= 0 for n in counts)
                and isinstance(metrics.sha256, str)):
            raise CheckpointError(f"its metrics prefix {head['metrics']!r} is not (records, "
                                  "bytes, sha256)")
    except (CheckpointError, KeyError, TypeError, ValueError, AttributeError) as e:
        raise CheckpointError(
            f"{path} was written by BPS {version} (checkpoint format {number}) but cannot be "
            f"read: {e}. Resume the run with BPS {version}, or start it again.") from e
    return Checkpoint(path, str(version), number, config, metrics, head["state"])


def load_checkpoint(path: Path, trust_env_entry_point: bool = False) -> RunState:
    """The run state saved in the run folder `path` (or in the checkpoint file `path`), with
    its method built from the stored configuration. Its environment is made to learn its
    dimensions: an entry point (`module:attr`) must be trusted."""
    from bps.envs.make import inspect_env, require_trusted_env
    from bps.methods.registry import get_method

    checkpoint = read_checkpoint(path)
    config = checkpoint.config
    require_trusted_env(config.env, path, trust_env_entry_point)
    method = get_method(config.method).build(config, inspect_env(config.env), config.run.seed)
    return checkpoint.restore(lambda tree: RunState.from_state_dict(tree, method,
                                                                    checkpoint.metrics.records))
