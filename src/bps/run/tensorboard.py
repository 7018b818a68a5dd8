"""Every metrics.jsonl record also as TensorBoard scalars (`--tensorboard`; the `tensorboard` extra).

The event files go to RUN_DIR/tensorboard, one scalar per numeric key of each record, at the
record's learning-episode count (the x-axis of the learning curves). A resumed run purges the
events past its checkpoint, which the interrupted process may have written but the resumed one
plays again, so that TensorBoard shows each iteration once.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from bps.errors import BPSError
from bps.run import files
from bps.run.records import METRICS_FILE, METRICS_LIMIT, TENSORBOARD_DIR

STEP_KEY = "episodes"
Record = dict[str, Any]


def require_tensorboard() -> None:
    """Raise a BPSError that says how to install the extra when TensorBoard is missing."""
    try:
        from torch.utils.tensorboard import SummaryWriter  # noqa: F401
    except ImportError as e:
        raise BPSError(
            f"--tensorboard needs the tensorboard package ({e}). Install the extra with "
            "`pip install -e '.[tensorboard]'` (or `pip install bps[tensorboard]`), or run "
            "without --tensorboard: metrics.jsonl holds the same numbers.") from e


def scalars(record: Record) -> dict[str, float]:
    """The numeric, finite values of a record (TensorBoard has no use for the others)."""
    out = {}
    for key, value in record.items():
        if isinstance(value, bool | int | float) and math.isfinite(value):
            out[key] = float(value)
    return out


def _resume_step(folder: Path, records_kept: int) -> int | None:
    """The first step a resumed run writes again: one past the last kept record's episodes."""
    if records_kept == 0:
        return None
    lines = files.read_text(folder / METRICS_FILE, METRICS_LIMIT).splitlines()[:records_kept]
    return int(json.loads(lines[-1])[STEP_KEY]) + 1


@contextmanager
def tensorboard_log(folder: Path, records_kept: int = 0,
                    then: Callable[[Record], None] | None = None
                    ) -> Iterator[Callable[[Record], None]]:
    """A record callback that writes TensorBoard scalars under `folder`, then calls `then`.

    `records_kept`: the records of metrics.jsonl that a resumed run keeps (0 for a new run)."""
    require_tensorboard()
    from torch.utils.tensorboard import SummaryWriter

    files.check_folder(folder / TENSORBOARD_DIR)  # never written through a link
    purge = _resume_step(folder, records_kept) if files.check_regular(folder / METRICS_FILE) \
        else None
    writer = SummaryWriter(log_dir=str(folder / TENSORBOARD_DIR), purge_step=purge)

    def write(record: Record) -> None:
        step = int(record[STEP_KEY])
        for key, value in scalars(record).items():
            writer.add_scalar(key, value, global_step=step)
        writer.flush()  # one record per iteration: a crash loses nothing already in metrics.jsonl
        if then is not None:
            then(record)

    try:
        yield write
    finally:
        writer.close()
