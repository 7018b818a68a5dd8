"""Sweeps: a grid of independent runs on a local process pool or a Ray cluster.

Every run lives in OUT/METHOD-TASK-sSEED. Finished runs are skipped (those finished at a smaller
budget than the sweep's go on to it, as `bps resume RUN --episodes N`), unfinished ones resume
from their checkpoints, so rerunning the same sweep after a crash, a killed worker or a lost
node completes it with nothing recomputed. A failing run is retried `retries` times (not one
whose environment breaks its contract: a retry replays the same episodes); if it keeps failing
it is reported with its error while the others go on. SIGTERM to the sweep stops its runs as
Ctrl-C does: each checkpoints, and no worker is left running; a second signal kills the
workers at once (their runs resume from their last periodic checkpoint). The workers end with
the sweep, however it ends (`bps.processes`).
"""

from __future__ import annotations

import logging
import shutil
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, BrokenExecutor, Future, ProcessPoolExecutor, wait
from contextlib import contextmanager
from multiprocessing import get_context
from pathlib import Path
from typing import Any, NamedTuple

from bps.errors import BPSError, EnvironmentContractError, ObservationScaleError
from bps.processes import WorkerPids, is_alive, require_main_guard, send_signal, start_worker
from bps.run.checkpoint import has_checkpoint
from bps.run.records import is_finished, read_config, read_metrics_checked

log = logging.getLogger(__name__)


class SweepRun(NamedTuple):
    method: str
    task: str
    seed: int
    folder: Path


class RunOutcome(NamedTuple):
    run: SweepRun
    status: str  # "finished", "skipped" (was finished before) or "failed"
    error: str = ""
    attempts: int = 0


def plan(methods: list[str], tasks: list[str], seeds: int, out: Path,
         first_seed: int = 0) -> list[SweepRun]:
    """The grid: seeds first_seed .. first_seed + seeds − 1 of every method (a registered name
    or a variant file) on every task, task by task in the order given (cheap tasks first end
    first). A folder is named by its seed, so the parts of a campaign split across machines by
    `first_seed` merge into one sweep folder."""
    return [SweepRun(m, t, s, out / f"{_label(m)}-{t}-s{s}") for t in tasks for m in methods
            for s in range(first_seed, first_seed + seeds)]


def _label(method: str) -> str:
    from bps.variants import is_variant_file

    return Path(method).stem if is_variant_file(method) else method


def finished_at(folder: Path, episodes: int) -> bool:
    """The run in `folder` finished at a budget of at least `episodes` (a larger budget extends
    a finished run)."""
    return is_finished(folder) and episodes <= read_config(folder).run.episodes


def is_complete(run: SweepRun, options: list[str]) -> bool:
    """The run finished at a budget no smaller than the one `options` give."""
    from bps.configure import config_from_options

    return is_finished(run.folder) and finished_at(
        run.folder, config_from_options(run.method, run.task, options).run.episodes)


def execute(run: SweepRun, options: list[str],
            stop_signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)) -> str:
    """Run (or resume) one grid point to its budget, in this process; returns its folder.
    `stop_signals` make the run checkpoint and stop (Runner)."""
    from bps.configure import config_from_options
    from bps.run.runner import Runner

    config = config_from_options(run.method, run.task, [
        *options, "--seed", str(run.seed), "--out", str(run.folder), "--workers", "1"])
    if finished_at(run.folder, config.run.episodes):
        return str(run.folder)
    if run.folder.exists() and not has_checkpoint(run.folder):
        shutil.rmtree(run.folder)  # killed before its first checkpoint: nothing to keep
    Runner(config, resume=has_checkpoint(run.folder), stop_signals=stop_signals).run()
    return str(run.folder)


def _execute_catching(run: SweepRun, options: list[str],
                      stop_signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM),
                      on_stop: Callable[[], None] = lambda: None) -> str | None:
    """`execute`, with its error as text (pools must not lose which run failed, and why).
    `on_stop` is called when a stop signal interrupted the run (it checkpointed), not a fault."""
    from bps.run.runner import RunInterrupted

    try:
        execute(run, options, stop_signals)
        return None
    except RunInterrupted as e:
        on_stop()
        return _error_text(e)
    except Exception as e:  # any failure of one run must not stop the sweep
        return _error_text(e)


REPEATED = (EnvironmentContractError, ObservationScaleError)
"""Errors that a retry would only repeat: the same episodes break the same way."""


def _worth_retrying(error: str) -> bool:
    """The error text (`_error_text`: it crosses processes and Ray as text) is not REPEATED."""
    return not error.startswith(tuple(f"{kind.__name__}: " for kind in REPEATED))


def _error_text(e: BaseException) -> str:
    detail = str(e) if isinstance(e, BPSError) else traceback.format_exc(limit=5)
    return f"{type(e).__name__}: {detail}"


def episodes_done(runs: list[SweepRun]) -> int:
    """Learning episodes logged so far by all runs, read from their folders."""
    # a line being written reads as cut: no warning here, the report names lasting problems
    rows = (read_metrics_checked(r.folder).rows for r in runs)
    return sum(r[-1]["episodes"] for r in rows if r)


def sweep(runs: list[SweepRun], options: list[str], parallel: int = 2, retries: int = 2,
          ray_init: dict[str, Any] | None = None,
          on_progress: Callable[[list[RunOutcome]], None] | None = None,
          poll_seconds: float = 2.0) -> list[RunOutcome]:
    """Complete every run of the grid; returns one outcome per run, in grid order.

    `ray_init` (e.g. {"address": "auto"} or {"num_cpus": 2}) runs each grid point as a Ray task;
    otherwise a local pool of `parallel` processes does. `on_progress` is called every
    `poll_seconds` with the outcomes so far (the run folders tell the episodes done).
    """
    if ray_init is None:
        require_main_guard("start the sweep with the `bps sweep` command")
    outcomes: dict[SweepRun, RunOutcome] = {
        r: RunOutcome(r, "skipped") for r in runs if is_complete(r, options)}
    backend: _Backend = _RayBackend(ray_init) if ray_init is not None else _PoolBackend(parallel)
    attempts: dict[SweepRun, int] = {}
    pending: dict[Any, SweepRun] = {}

    def start(run: SweepRun) -> None:
        attempts[run] = attempts.get(run, 0) + 1
        pending[backend.submit(run, options)] = run

    on_main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _raise_interrupt) if on_main_thread else None
    interrupted, by_signal, killed = True, False, 0
    try:
        for run in runs:
            if run not in outcomes:
                start(run)
        while pending:
            for handle, error in backend.collect(list(pending), poll_seconds):
                run = pending.pop(handle)
                if error is None:
                    outcomes[run] = RunOutcome(run, "finished", attempts=attempts[run])
                elif attempts[run] <= retries and _worth_retrying(error):
                    log.warning("run %s failed (attempt %d), retrying: %s", run.folder.name,
                                attempts[run], error)
                    start(run)
                else:
                    outcomes[run] = RunOutcome(run, "failed", error, attempts[run])
            if on_progress is not None:
                on_progress(list(outcomes.values()))
        interrupted = False
    except KeyboardInterrupt:
        by_signal = True
    finally:
        if interrupted:  # the workers checkpoint; a second Ctrl-C or SIGTERM kills them
            with _second_signal(on_main_thread) as hurry:
                killed = backend.close(True, list(pending), hurry)
        else:
            backend.close(False, [])
        if on_main_thread:
            signal.signal(signal.SIGTERM, previous)
    if by_signal:
        raise SweepInterrupted(
            "Sweep stopped: the runs in flight wrote checkpoints"
            + (f", except {killed} that were killed (by a second signal, or not stopped "
               "within a minute; they resume from their last periodic checkpoint)"
               if killed else "")
            + ". Rerun the same command to go on: finished runs are skipped, the others resume.")
    return [outcomes[r] for r in runs]


class SweepInterrupted(BPSError):
    """Ctrl-C or SIGTERM stopped the sweep; its runs can be resumed by rerunning it."""


@contextmanager
def _second_signal(active: bool) -> Iterator[threading.Event]:
    """An event set by the next Ctrl-C or SIGTERM while the workers are being stopped."""
    hurry = threading.Event()
    if not active:
        yield hurry
        return
    previous = {s: signal.signal(s, lambda signum, frame: hurry.set())
                for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield hurry
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"sweep stopped by {signal.Signals(signum).name}")


class _Backend:
    def submit(self, run: SweepRun, options: list[str]) -> Any:
        raise NotImplementedError

    def collect(self, handles: list[Any], timeout: float) -> list[tuple[Any, str | None]]:
        """Handles that completed within `timeout`, with their error (None: success)."""
        raise NotImplementedError

    def close(self, interrupted: bool, pending: list[Any],
              hurry: threading.Event | None = None) -> int:
        """Release the workers; when `interrupted`, stop the `pending` runs first (they write
        checkpoints), unless `hurry` is set. Returns how many workers were killed instead."""
        return 0


class _Worker:
    """What a pool worker process knows of the sweep's stop."""

    stopping = False  # the sweep has told this worker to stop: it starts no further run
    running = False  # a run is being executed (its Runner may have its own signal handlers)

    @classmethod
    def stop(cls) -> None:
        cls.stopping = True


def _prepare_worker() -> None:
    """Pool initializer (after `start_worker` told the sweep this worker's pid). Ctrl-C in a
    terminal reaches the sweep and all its workers; the workers ignore it and wait for the
    sweep's single SIGTERM, since a second signal would make a Runner stop without writing its
    checkpoint."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, _stop_worker)


def _stop_worker(signum: int, frame: object) -> None:
    """SIGTERM to a worker outside a Runner's own handler (before or between runs)."""
    _Worker.stop()
    if _Worker.running:
        raise KeyboardInterrupt(f"worker stopped by {signal.Signals(signum).name}")


def _execute_in_pool(run: SweepRun, options: list[str]) -> str | None:
    """`_execute_catching` in a pool worker: once stopped, a worker lets the runs still queued
    to it go unstarted (the sweep resumes them when it is rerun)."""
    if _Worker.stopping:
        return "not started: the sweep is stopping"
    _Worker.running = True
    try:  # Ctrl-C stays ignored: only the sweep's SIGTERM stops the run
        return _execute_catching(run, options, (signal.SIGTERM,), on_stop=_Worker.stop)
    except KeyboardInterrupt as e:  # SIGTERM outside the Runner's own handler (_stop_worker)
        return _error_text(e)
    finally:
        _Worker.running = False


class _PoolBackend(_Backend):
    def __init__(self, parallel: int) -> None:
        self.parallel = parallel
        self.context = get_context("forkserver")
        self.pool_of: dict[Future[str | None], ProcessPoolExecutor] = {}
        self._start_pool()

    def _start_pool(self) -> None:
        # each pool has its own pids, so that only the current pool's are ever signalled
        self.pids = WorkerPids(self.context)
        self.pool = ProcessPoolExecutor(max_workers=self.parallel, mp_context=self.context,
                                        initializer=start_worker,
                                        initargs=(self.pids.queue, _prepare_worker))

    def submit(self, run: SweepRun, options: list[str]) -> Any:
        future = self.pool.submit(_execute_in_pool, run, options)
        self.pool_of[future] = self.pool
        return future

    def collect(self, handles: list[Any], timeout: float) -> list[tuple[Any, str | None]]:
        done, _ = wait(handles, timeout=timeout, return_when=FIRST_COMPLETED)
        out = []
        for f in done:
            pool = self.pool_of.pop(f)
            try:
                out.append((f, f.result()))
            except Exception as e:  # a worker process that died (killed, out of memory)
                out.append((f, f"{type(e).__name__}: {e}"))
                if isinstance(e, BrokenExecutor) and pool is self.pool:
                    # a killed worker breaks the whole pool: a fresh one runs the retries
                    self.pool.shutdown(wait=False, cancel_futures=True)
                    self._start_pool()
        return out

    def worker_pids(self) -> list[int]:
        """The pids of the current pool's workers that have started."""
        return self.pids.current()

    def close(self, interrupted: bool, pending: list[Any],
              hurry: threading.Event | None = None) -> int:
        if not interrupted:
            self.pool.shutdown(wait=True, cancel_futures=True)
            return 0
        # SIGTERM makes a worker's Runner checkpoint and stop, and the worker start no run
        # still queued to it. Each worker gets it once (a second one would make its Runner
        # stop without a checkpoint), workers that start late too; SIGKILL after a minute,
        # or at once on `hurry`.
        self.pool.shutdown(wait=False, cancel_futures=True)
        hurry = hurry or threading.Event()
        signalled: set[int] = set()
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not hurry.is_set():
            pids = self.worker_pids()
            for pid in set(pids) - signalled:
                send_signal(pid, signal.SIGTERM)
                signalled.add(pid)
            if not any(is_alive(pid) for pid in pids):
                return 0
            hurry.wait(0.5)
        return sum(send_signal(pid, signal.SIGKILL) for pid in self.worker_pids()
                   if is_alive(pid))


class _RayBackend(_Backend):
    def __init__(self, init: dict[str, Any]) -> None:
        try:
            import ray
        except ImportError as e:
            raise BPSError("Ray is not installed. Install the extra (pip install -e '.[ray]'), "
                           "or drop --ray to use the local process pool.") from e
        self.ray = ray
        if not ray.is_initialized():
            ray.init(**init, log_to_driver=False)
        self.remote = ray.remote(num_cpus=1, max_retries=0)(_execute_catching)

    def submit(self, run: SweepRun, options: list[str]) -> Any:
        return self.remote.remote(run, options)

    def close(self, interrupted: bool, pending: list[Any],
              hurry: threading.Event | None = None) -> int:
        """Ray's cancel interrupts a running task like Ctrl-C: its Runner checkpoints."""
        if interrupted:
            for ref in pending:
                self.ray.cancel(ref)
        return 0

    def collect(self, handles: list[Any], timeout: float) -> list[tuple[Any, str | None]]:
        done, _ = self.ray.wait(handles, num_returns=1, timeout=timeout)
        out = []
        for ref in done:
            try:
                out.append((ref, self.ray.get(ref)))
            except Exception as e:  # a lost node or a killed worker: retried like a failure
                out.append((ref, f"{type(e).__name__}: {e}"))
        return out
