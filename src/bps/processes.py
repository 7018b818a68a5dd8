"""The worker processes BPS starts: they end with the process that started them, and a script
that would start its run again in each of them is stopped before the first one starts.

Workers come from multiprocessing's forkserver, so the process that asked for them is not
their parent: the forkserver is, and it lives as long as any worker does. A worker therefore
watches the sentinel of the process that asked for it (readable once that process is gone,
even after SIGKILL) and exits; with every worker gone the forkserver and the resource tracker
see their pipes close and exit too. Linux's parent-death signal covers the forkserver's death.

A forkserver worker imports the main module again (as `__mp_main__`) before it runs anything,
as `spawn` does, so that objects defined there unpickle. A script that starts a run at its top
level, outside `if __name__ == "__main__":`, would start it again in every worker.
"""

from __future__ import annotations

import ast
import contextlib
import ctypes
import logging
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from multiprocessing.connection import wait
from pathlib import Path
from types import FrameType, ModuleType
from typing import Any

from bps.errors import BPSError

log = logging.getLogger(__name__)

PR_SET_PDEATHSIG = 1
"""prctl(2) option: the signal this process gets when its parent thread exits (Linux)."""
GUARD = 'if __name__ == "__main__":'


class ScriptGuardError(BPSError, SystemExit):
    """A script starts BPS's worker processes from its top level, outside the main guard.

    It is a SystemExit too: left uncaught, Python prints its one-line message and exits with
    status 1, without a traceback."""

    def __init__(self, message: str) -> None:
        super().__init__(message)
        self.code = message


def require_main_guard(instead: str) -> None:
    """Refuse to start worker processes that would run the caller again: in a worker importing
    the main module (it stops at once), or at the top level of a script outside its main guard
    (before anything is created). `instead` is the way to do without them, for the message."""
    if getattr(mp.current_process(), "_inheriting", False):  # multiprocessing's own test
        # a forkserver worker ends silently on SystemExit: say why, once per worker
        main = getattr(sys.modules.get("__mp_main__"), "__file__", None) or "the main module"
        print(f"bps: a worker process stopped: importing {main} "
              f"again started BPS's worker processes anew. Put the script's code under "
              f"`{GUARD}`.", file=sys.stderr, flush=True)
        raise SystemExit(1)
    found = _unguarded_top_level_line()
    if found is not None:
        path, line = found
        raise ScriptGuardError(
            f"{path} starts BPS's worker processes at its top level (line {line}), outside "
            f"`{GUARD}`: each worker imports the script again and would start them anew. Put "
            f"the script's code under `{GUARD}` (as the README shows), or {instead}.")


class WorkerStartError(BPSError):
    """Worker processes ended while starting, before they ran any of BPS's code."""


def start_failure(what: str) -> WorkerStartError:
    """The error for `what` (worker processes) that all ended before their initializer ran."""
    file = _main_file()
    if file is None:
        cause = "the system may be out of memory or of processes"
    else:
        cause = (f"each imports {file} again, so a script must start BPS only under `{GUARD}`, "
                 "and its other top-level code must run in any process; fix the script, or "
                 "run without worker processes (workers=1)")
    return WorkerStartError(f"The {what} ended while starting, before they ran any of BPS (see "
                            f"the messages above): {cause}.")


def _main_file() -> str | None:
    """The file that a worker process runs again as `__mp_main__`, if any: a script, or a
    module run with `-m` (a package's `__main__` is not run again)."""
    main = sys.modules.get("__main__")
    name = getattr(getattr(main, "__spec__", None), "name", None)
    if name is not None and (name == "__main__" or name.endswith(".__main__")):
        return None
    file = getattr(main, "__file__", None)
    return file if isinstance(file, str) else None


def _unguarded_top_level_line() -> tuple[str, int] | None:
    """(file, line) of the main module's top-level statement being executed, if a worker would
    execute it too: no test of `__name__` encloses it or comes before it."""
    file, main = _main_file(), sys.modules.get("__main__")
    if file is None or main is None:
        return None
    frame = _module_frame(main, file)
    if frame is None:  # another thread, or the main module is not executing its body
        return None
    try:
        tree = ast.parse(Path(file).read_text(), file)
    except (OSError, SyntaxError, ValueError):  # no source to read: the worker's own test stays
        return None
    line = frame.f_lineno
    for statement in tree.body:
        if statement.lineno <= line <= (statement.end_lineno or statement.lineno):
            enclosing = [n for n in ast.walk(statement) if isinstance(n, ast.If | ast.While)
                         and n.lineno <= line <= (n.end_lineno or n.lineno)]
            return None if any(_tests_name(n.test) for n in enclosing) else (file, line)
        if isinstance(statement, ast.If) and _tests_name(statement.test):
            return None  # e.g. `if __name__ != "__main__": sys.exit()` before it
    return None


def _module_frame(main: ModuleType, file: str) -> FrameType | None:
    frame: FrameType | None = sys._getframe()
    while frame is not None:
        if frame.f_code.co_name == "<module>" and frame.f_globals is vars(main):
            with contextlib.suppress(OSError):
                if os.path.samefile(frame.f_code.co_filename, file):
                    return frame
            return None
        frame = frame.f_back
    return None


def _tests_name(test: ast.expr) -> bool:
    return any(isinstance(n, ast.Name) and n.id == "__name__" for n in ast.walk(test))


def start_worker(announce: Any, initializer: Callable[..., None], *args: Any) -> None:
    """A pool's initializer: end with the process that asked for this one, tell it this pid
    (`WorkerPids`), then run `initializer(*args)`."""
    _die_with_parent()
    announce.put(os.getpid())
    initializer(*args)


def _die_with_parent() -> None:
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    parent = mp.parent_process()
    if parent is None or parent.sentinel is None:
        return
    sentinel = parent.sentinel

    def watch() -> None:
        wait([sentinel])  # readable once the process that asked for this worker is gone
        os._exit(1)

    threading.Thread(target=watch, name="bps-parent-watch", daemon=True).start()


class WorkerPids:
    """The pids of a pool's workers, as they announce them (`start_worker`), so that the pool
    can be ended at once without reaching into the executor."""

    def __init__(self, context: Any) -> None:
        self.queue = context.SimpleQueue()
        self.pids: set[int] = set()

    def current(self) -> list[int]:
        while not self.queue.empty():
            self.pids.add(self.queue.get())
        return sorted(self.pids)

    def kill(self, grace: float = 2.0) -> int:
        """SIGTERM every worker, SIGKILL those still there after `grace` seconds; returns how
        many needed SIGKILL."""
        pids = [pid for pid in self.current() if send_signal(pid, signal.SIGTERM)]
        deadline = time.monotonic() + grace
        while pids and time.monotonic() < deadline:
            time.sleep(0.02)
            pids = [pid for pid in pids if is_alive(pid)]
        return sum(send_signal(pid, signal.SIGKILL) for pid in pids)


def send_signal(pid: int, signum: int) -> bool:
    """Send `signum` to `pid`; False if no such process is left."""
    try:
        os.kill(pid, signum)
    except (ProcessLookupError, PermissionError):  # gone (PermissionError: its pid was reused)
        return False
    return True


def is_alive(pid: int) -> bool:
    """`pid` runs (a zombie, exited but not yet reaped by its parent, does not)."""
    if not Path("/proc/self/stat").exists():  # no /proc: a zombie counts as alive
        return send_signal(pid, 0)
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:  # gone
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")
