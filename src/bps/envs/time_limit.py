"""A wall-clock limit on one episode, so that an environment that hangs stops the run with an
error instead of hanging it.

The limit is a SIGALRM timer in the process that plays the episode (a worker, or the main
thread of the main process; elsewhere there is none). Its handler raises `EpisodeTimeout`
wherever the episode is, in Python code or in a wait that a signal interrupts (a sleep, a
socket, a lock). `EpisodeTimeout` is a BaseException, as KeyboardInterrupt is, so that an
environment's own `except Exception` cannot swallow it. Compiled code that never returns to
Python is not interrupted; a second Ctrl-C or SIGTERM still ends the run and its workers.
"""

from __future__ import annotations

import signal
import threading
from collections.abc import Iterator
from contextlib import contextmanager


class EpisodeTimeout(BaseException):
    """The episode ran past its wall-clock limit of `seconds`."""

    def __init__(self, seconds: float) -> None:
        super().__init__(seconds)
        self.seconds = seconds


@contextmanager
def episode_time_limit(seconds: float) -> Iterator[None]:
    """Raise EpisodeTimeout in the body once it has run `seconds` (0: no limit)."""
    if seconds <= 0 or threading.current_thread() is not threading.main_thread():
        yield
        return

    def expire(signum: int, frame: object) -> None:
        raise EpisodeTimeout(seconds)

    previous = signal.signal(signal.SIGALRM, expire)
    try:
        signal.setitimer(signal.ITIMER_REAL, seconds)
        yield
    finally:
        try:
            signal.setitimer(signal.ITIMER_REAL, 0)
        finally:
            signal.signal(signal.SIGALRM, signal.SIG_DFL if previous is None else previous)
