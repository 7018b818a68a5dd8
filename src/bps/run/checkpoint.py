"""Atomic checkpoints of a run: the method's state and the runner's, in one pickle."""

from __future__ import annotations

import os
import pickle
from pathlib import Path
from typing import Any

from bps.errors import CheckpointError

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


def load_checkpoint(folder: Path) -> Any:
    path = folder / CHECKPOINT_FILE
    if not path.exists():
        raise CheckpointError(
            f"No checkpoint in {folder}: nothing to resume. Start the run without --resume "
            "(or point --out at the folder of an interrupted run).")
    try:
        with path.open("rb") as f:
            payload = pickle.load(f)
        if not isinstance(payload, dict) or payload.get("format") != FORMAT:
            raise ValueError(f"unknown checkpoint format {payload.get('format')!r}")
        return payload["state"]
    except Exception as e:  # pickle raises many types on corrupt input
        raise CheckpointError(
            f"The checkpoint {path} is corrupt or from another BPS version ({type(e).__name__}: "
            f"{e}). Delete the run folder and start again, or use another --out.") from e
