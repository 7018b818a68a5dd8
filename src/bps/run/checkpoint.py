"""Atomic checkpoints of a run: the method's state and the runner's, in one pickle.

Loading never runs code from the file: `safe_pickle` admits only the classes and functions a
BPS checkpoint is made of, unless the caller trusts the folder (`trust=True`, plain pickle).
"""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

from bps.errors import CheckpointError, ConfigError, UnsafeCheckpointError
from bps.run.safe_pickle import safe_load

CHECKPOINT_FILE = "checkpoint.pkl"
FORMAT = 1


def save_checkpoint(folder: Path, state: Any) -> None:
    """Write to a temporary file and rename, so a crash never leaves a half-written one."""
    path = folder / CHECKPOINT_FILE
    tmp = path.with_suffix(".tmp")
    with tmp.open("wb") as f:
        pickle.dump({"format": FORMAT, "state": state}, f, protocol=pickle.HIGHEST_PROTOCOL)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load_checkpoint(folder: Path, expected: type | None = None, trust: bool = False) -> Any:
    """The state saved in `folder`, checked to be an `expected` instance (default: the
    runner's RunState).

    Raises UnsafeCheckpointError if the file names anything outside the allow-list (unless
    `trust`), CheckpointError if it is missing, damaged or not a BPS checkpoint.
    """
    if expected is None:
        from bps.run.runner import RunState  # the runner imports this module

        expected = RunState
    path = folder / CHECKPOINT_FILE
    if not path.is_file():
        raise CheckpointError(
            f"No checkpoint in {folder}: nothing to resume. Start the run without --resume "
            "(or point at the folder of an interrupted run).")
    try:
        with path.open("rb") as f:
            payload = pickle.load(f) if trust else safe_load(f, str(path))
    except (UnsafeCheckpointError, ConfigError):  # refused, or a method's extra is missing
        raise
    except Exception as e:  # unpickling raises many types on damaged input
        raise CheckpointError(
            f"The checkpoint {path} is damaged and cannot be read ({type(e).__name__}: {e}); "
            "it was probably cut by a crash or a full disk. Delete the run folder and start "
            "again, or use another --out.") from e
    is_payload = isinstance(payload, dict) and {"format", "state"} <= payload.keys()
    if is_payload and payload["format"] != FORMAT:
        raise CheckpointError(
            f"{path} has checkpoint format {payload['format']!r}; this BPS reads format "
            f"{FORMAT}. Resume it with the BPS version that wrote it, or start the run again.")
    state = payload["state"] if is_payload else None
    if not isinstance(state, expected):
        raise CheckpointError(
            f"{path} is a pickle but not a BPS checkpoint: expected a dict with the format "
            f"number and a {expected.__name__}, got {_describe(payload)}. Point at a folder "
            "written by `bps run`, or delete this file and start the run again.")
    return state


def _describe(payload: Any) -> str:
    if isinstance(payload, dict) and "state" in payload:
        return f"a dict whose state is a {type(payload['state']).__name__}"
    if isinstance(payload, dict):
        return f"a dict with keys {sorted(map(str, payload))[:5]}"
    return f"a {type(payload).__name__}"
