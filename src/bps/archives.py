"""The zip archives BPS writes (policy `.npz` files, checkpoints), and how to tell a damaged one
from one that is not BPS's: every member of a zip carries the CRC-32 of its bytes, and its
directory the names and offsets of its members, so a flipped or lost byte shows."""

from __future__ import annotations

import io
import zipfile
import zlib
from pathlib import Path

from bps.errors import CheckpointError

ZIP_MAGIC = b"PK\x03\x04"
"""The first bytes of a zip archive (and of every .npz)."""

READ_ERRORS = (zipfile.BadZipFile, EOFError, NotImplementedError, zlib.error, ValueError,
               OSError)
"""What zipfile raises on a damaged archive: a bad CRC, a cut file, a garbled header
(NotImplementedError: a "version needed" or compression method it does not know)."""


def damage(data: bytes) -> str | None:
    """What is wrong with the zip archive `data`, or None if it passes the zip's own checks."""
    if not data.startswith(ZIP_MAGIC):
        return "it does not begin as a zip archive (.npz) does"
    try:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            bad = z.testzip()
    except READ_ERRORS as e:
        return f"its zip structure is broken ({type(e).__name__}: {e})"
    return None if bad is None else f"its member {bad} fails its CRC-32 check"


def unreadable_policy(path: str | Path, data: bytes | None, error: Exception, expected: str,
                      kind: str = "a policy") -> CheckpointError:
    """The error for a policy file that `np.load` could not read (`error`): damaged, or a file
    that is not `kind` of policy (`expected` says which files are)."""
    if data is None:
        try:
            data = Path(path).read_bytes()
        except OSError:
            data = None
    if data is not None and not data.startswith(ZIP_MAGIC):
        return CheckpointError(
            f"{path} is not a policy file: its first bytes are not those of a .npz (zip) "
            f"archive, so it is damaged or another kind of file. Expected {expected}.")
    found = damage(data) if data is not None else None
    if found is not None:
        return CheckpointError(
            f"The policy file {path} is damaged: {found}. Its bytes changed after BPS wrote it "
            "(a cut or failed copy, a full or failing disk, an edit): copy it again from where "
            "it came from, or take the run folder's other policy file.")
    return CheckpointError(f"Cannot read {kind} from {path}: {error}. Expected {expected}.")
