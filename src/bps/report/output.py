"""The report's output folder: created by a report, or written into only when asked (--force).

A marker file says that a folder holds a report, so that a later report may replace and remove
the files it names there, and nothing else is ever overwritten by surprise.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from bps.errors import BPSError

MARKER = ".bps-report"
MARKER_TEXT = ("This folder was written by `bps report`. A later report into it replaces (and "
               "removes, when it has none to write) the files that bps.report.OUTPUTS names.\n")


def is_report_folder(folder: Path) -> bool:
    return (folder / MARKER).is_file()


@contextmanager
def claim_folder(folder: Path, force: bool = False) -> Iterator[Path]:
    """Make `folder` a report folder (new, empty, an earlier report's, or any with `force`);
    an unwritable one raises OSError (the CLI words it as one paragraph)."""
    if folder.exists() and not folder.is_dir():
        raise BPSError(f"The report's --out {folder} is a file; pass a folder.")
    if folder.exists() and any(folder.iterdir()) and not is_report_folder(folder) and not force:
        raise BPSError(
            f"{folder} holds files that `bps report` did not write (it has no {MARKER} marker). "
            "A report replaces and removes files there, so it does not write into such a folder: "
            "choose a new --out folder, or pass --force to write into this one anyway.")
    folder.mkdir(parents=True, exist_ok=True)
    (folder / MARKER).write_text(MARKER_TEXT)
    yield folder
