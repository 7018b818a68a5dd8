"""The files of a run folder, opened so that the folder's contents cannot redirect them.

Every file BPS reads from or writes into a run folder must be a regular file in it: a symbolic
link (pointing anywhere), a FIFO, a device or a socket in its place is refused with a
RunFileError, before a byte moves. Reads open with O_NOFOLLOW | O_NONBLOCK (a FIFO does not
block, a link is not followed), check the opened file with fstat and read at most a bound;
writes go to a temporary file beside the target and replace it with `os.replace`, so a reader
never sees half a file; appends (metrics.jsonl) open the existing file with the same flags.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import BinaryIO

from bps.errors import RunFileError, WriteError

MiB = 1 << 20
READ_FLAGS = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC
WRITE_FLAGS = os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISLNK, "a symbolic link"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISDIR, "a folder")):
        if test(mode):
            return name
    return "not a regular file"


def refusal(path: Path, kind: str) -> RunFileError:
    return RunFileError(
        f"{path} is {kind}, not a regular file. BPS reads and writes only regular files inside "
        "a run folder (never through a link, a FIFO or a device, which could point anywhere or "
        "never end): replace it with the file the run wrote, or remove it.")


def _opened(path: Path, flags: int, mode: int = 0o644) -> int:
    """A descriptor of the regular file `path` (FileNotFoundError if absent and not created)."""
    try:
        fd = os.open(path, flags, mode)
    except OSError as e:
        if e.errno == errno.ELOOP:  # O_NOFOLLOW met a link
            raise refusal(path, "a symbolic link") from None
        if e.errno == errno.ENXIO:  # a FIFO opened for writing with no reader
            raise refusal(path, "a FIFO (named pipe)") from None
        raise
    try:
        st = os.fstat(fd)
    except OSError:
        os.close(fd)
        raise
    if not stat.S_ISREG(st.st_mode):
        os.close(fd)
        raise refusal(path, _kind(st.st_mode))
    return fd


def check_regular(path: Path) -> bool:
    """True if `path` is a regular file, False if it is absent; refused if it is anything else."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    if not stat.S_ISREG(st.st_mode):
        raise refusal(path, _kind(st.st_mode))
    return True


def check_folder(path: Path) -> bool:
    """True if `path` is a folder (not a link to one), False if it is absent; refused otherwise."""
    try:
        st = os.lstat(path)
    except FileNotFoundError:
        return False
    if not stat.S_ISDIR(st.st_mode):
        kind = _kind(st.st_mode)
        raise RunFileError(
            f"{path} is {'a regular file' if kind == 'not a regular file' else kind}, not a "
            "folder. BPS writes only into real folders inside a run folder (never through a "
            "link, which could point anywhere): remove it.")
    return True


def _too_large(path: Path, size: int, limit: int) -> RunFileError:
    return RunFileError(
        f"{path} holds {size} bytes, more than the {limit} that BPS reads from such a file, so "
        "it was not written by BPS (or was damaged). Replace it with the file the run wrote.")


@contextmanager
def open_for_reading(path: Path, limit: int) -> Iterator[BinaryIO]:
    """The regular file `path`, open for reading, of at most `limit` bytes (FileNotFoundError
    if absent)."""
    fd = _opened(path, READ_FLAGS)
    with os.fdopen(fd, "rb") as f:
        size = os.fstat(fd).st_size
        if size > limit:
            raise _too_large(path, size, limit)
        yield f


def read_bytes(path: Path, limit: int) -> bytes:
    """The bytes of the regular file `path`, at most `limit` (FileNotFoundError if absent)."""
    with open_for_reading(path, limit) as f:
        data = f.read(limit + 1)  # the file may grow after fstat
    if len(data) > limit:
        raise _too_large(path, len(data), limit)
    return data


def read_text(path: Path, limit: int) -> str:
    """`read_bytes` as UTF-8 text (UnicodeDecodeError if it is not)."""
    return read_bytes(path, limit).decode("utf-8")


def temporary_name(path: Path) -> Path:
    """Where `replace_with` writes `path` first: a hidden file beside it."""
    return path.with_name(f".{path.name}.tmp")


@contextmanager
def replace_with(path: Path, sync: bool = False) -> Iterator[BinaryIO]:
    """A file to write the new `path` into: a temporary file beside it, which replaces `path`
    when the block ends (and is removed if it raises). `path`, if present, must be a regular
    file. With `sync`, the bytes and the rename are on disk when the block returns."""
    check_regular(path)
    tmp = temporary_name(path)
    try:
        os.unlink(tmp)  # a crash's leftover (a link there is removed, never followed)
    except FileNotFoundError:
        pass
    fd = _opened(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | WRITE_FLAGS)
    try:
        with os.fdopen(fd, "wb") as f:
            yield f
            f.flush()
            if sync:
                os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    if sync:
        sync_folder(path.parent)


FULL = {errno.ENOSPC: "the disk is full", errno.EDQUOT: "the disk quota is used up"}
"""The errors of a disk that has no room left, and what they mean."""


@contextmanager
def writing(path: Path) -> Iterator[None]:
    """The OSErrors of the block, which writes `path`, as a WriteError that names it (the
    system names no file when a disk fills up)."""
    try:
        yield
    except OSError as e:
        why = FULL.get(e.errno or 0)
        fix = (f" ({why}). Free space on its disk." if why else
               ". Check that its disk is still there and writable.")
        raise WriteError(f"Cannot write {path}: {e.strerror or e}{fix}") from e


def write_bytes(path: Path, data: bytes, sync: bool = False) -> None:
    """Replace `path` by a file holding `data` (`replace_with`)."""
    with replace_with(path, sync) as f:
        f.write(data)


def write_text(path: Path, text: str, sync: bool = False) -> None:
    write_bytes(path, text.encode("utf-8"), sync)


def open_append(path: Path, create: bool = True) -> BinaryIO:
    """The regular file `path`, open for appending (created if absent and `create`)."""
    flags = os.O_WRONLY | os.O_APPEND | WRITE_FLAGS | (os.O_CREAT if create else 0)
    return os.fdopen(_opened(path, flags), "ab")


def open_update(path: Path) -> BinaryIO:
    """The existing regular file `path`, open for reading and writing (to truncate it)."""
    return os.fdopen(_opened(path, os.O_RDWR | WRITE_FLAGS), "r+b")


def sync_folder(folder: Path) -> None:
    """Make the folder's entries durable (a rename is on disk, not only the file's bytes)."""
    fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def size_of(path: Path) -> int:
    """Bytes of a file, or of the regular files below a folder; links and special files count
    0 and are never followed."""
    st = os.lstat(path)
    if stat.S_ISREG(st.st_mode):
        return st.st_size
    if not stat.S_ISDIR(st.st_mode):
        return 0
    total = 0
    for root, _, names in os.walk(path):  # os.walk does not follow links to folders
        for name in names:
            child = os.lstat(os.path.join(root, name))
            total += child.st_size if stat.S_ISREG(child.st_mode) else 0
    return total
