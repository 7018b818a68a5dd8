"""Plays batches of (policy, episode seeds), serially or over worker processes.

Every episode carries its own seed, so serial and parallel evaluation give identical numbers,
and an episode lost with a dead worker can be replayed on a fresh one with the same result.

Two kinds of work share the workers' cores: learning episodes, which the method waits for
(`__call__`), and measurements, which it does not (`submit`: the runner's re-evaluation of
candidates for the best-so-far curve). Measurements run on background workers of their own
(one fewer than the learning workers, at least one), so they never queue in front of learning
episodes, and they fill the cores that the learning workers leave idle while the main process
fits the GP or trains critics, or plays a single query.

Every episode has a wall-clock limit (`bps.envs.time_limit`). The workers end with the process
that started them (`bps.processes`); an evaluator left by an exception (an error, a second
Ctrl-C) kills them at once rather than waiting for the episodes they are playing.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import signal
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any, NamedTuple

from bps.config import EnvConfig, RunConfig
from bps.envs.make import make_env
from bps.envs.rollout import Episode, play_episode
from bps.envs.time_limit import EpisodeTimeout, episode_time_limit
from bps.errors import BPSError, RolloutError
from bps.policies.saved import Policy
from bps.processes import WorkerPids, require_main_guard, start_failure, start_worker

log = logging.getLogger(__name__)

LOST_WORKER_RETRIES = 2
"""Times a batch is replayed on a fresh pool after a worker died before giving up."""


class WorkerLostError(BPSError):
    """A rollout worker died (killed, out of memory, a crash inside the environment) repeatedly."""


class EvalJob(NamedTuple):
    """Play `policy` once per seed; keep transitions when `record` (learning episodes)."""

    policy: Policy
    seeds: tuple[int, ...]
    record: bool = True


Task = tuple[Policy, int, bool]

_worker_env: Any = None
_worker_config: EnvConfig | None = None
_worker_timeout = 0.0

NO_WORKERS = "pass workers=1 to play every episode in this process"
"""What a script without a main guard can do instead of starting worker processes."""


def _init_worker(config: EnvConfig, timeout: float, worker_process: bool = True) -> None:
    global _worker_env, _worker_config, _worker_timeout
    if worker_process:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and checkpoints
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _worker_config, _worker_timeout = config, timeout
    _worker_env = make_env(config)


def _play(task: Task) -> Episode:
    policy, seed, record = task
    assert _worker_config is not None
    c = _worker_config
    try:
        with episode_time_limit(_worker_timeout):
            return play_episode(_worker_env, policy, seed, c.gamma, c.reward_scale,
                                c.survival_bonus, record)
    except EpisodeTimeout as e:  # outside the environment's calls (those name the call)
        raise RolloutError(
            f"An episode of {c.env_id} (seed {seed}) did not finish within its limit of "
            f"{e.seconds:g} s. Raise --episode-timeout (run.episode_timeout; 0: no "
            "limit).") from None


def _play_chunk(tasks: list[Task]) -> list[Episode]:
    return [_play(t) for t in tasks]


def default_workers() -> int:
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


def resolve_workers(workers: int) -> int:
    """The processes `Evaluator(config, workers)` plays on (0: one per core)."""
    return workers if workers > 0 else default_workers()


def check_workers_can_start(workers: int) -> None:
    """Before anything is created: a script that would start again in every worker process
    (no main guard) is stopped with the fix (`bps.processes.require_main_guard`)."""
    if resolve_workers(workers) > 1:
        require_main_guard(NO_WORKERS)


def _flatten(jobs: Sequence[EvalJob]) -> list[Task]:
    return [(job.policy, seed, job.record) for job in jobs for seed in job.seeds]


def _regroup(jobs: Sequence[EvalJob], flat: list[Episode]) -> list[list[Episode]]:
    out, i = [], 0
    for job in jobs:
        out.append(flat[i : i + len(job.seeds)])
        i += len(job.seeds)
    return out


class _Pool:
    """A process pool that replays the chunks of a dead worker on a fresh pool."""

    def __init__(self, config: EnvConfig, workers: int, timeout: float) -> None:
        require_main_guard(NO_WORKERS)
        self.config, self.workers, self.timeout = config, workers, timeout
        self.executor = self._start()

    def _start(self) -> ProcessPoolExecutor:
        context = mp.get_context("forkserver")
        self.pids = WorkerPids(context)
        return ProcessPoolExecutor(self.workers, mp_context=context, initializer=start_worker,
                                   initargs=(self.pids.queue, _init_worker, self.config,
                                             self.timeout))

    def submit(self, tasks: list[Task], chunks: int) -> list[tuple[list[Task], Future]]:
        size = max(1, -(-len(tasks) // chunks))
        parts = [tasks[i : i + size] for i in range(0, len(tasks), size)]
        return [(part, self._submit_part(part)) for part in parts]

    def _submit_part(self, part: list[Task]) -> Future:
        try:
            return self.executor.submit(_play_chunk, part)
        except BrokenProcessPool:
            self._restart()
            return self.executor.submit(_play_chunk, part)

    def gather(self, submitted: list[tuple[list[Task], Future]]) -> list[Episode]:
        """Results in order; chunks lost with a dead worker are replayed (same seeds)."""
        for attempt in range(LOST_WORKER_RETRIES + 1):
            results: list[list[Episode] | None] = []
            lost = False
            for _, future in submitted:
                try:
                    results.append(future.result())
                except BrokenProcessPool:
                    results.append(None)
                    lost = True
            if not lost:
                return [e for chunk in results if chunk is not None for e in chunk]
            if not self.pids.current():  # none ran its initializer: a replay would end alike
                raise start_failure(f"rollout worker processes of {self.config.env_id}")
            if attempt == LOST_WORKER_RETRIES:
                break
            log.warning("a rollout worker died; replaying its episodes on a fresh worker "
                        "(their seeds give the same numbers)")
            self._restart()
            submitted = [(part, future) if done is not None else (part, self._submit_part(part))
                         for (part, future), done in zip(submitted, results, strict=True)]
        raise WorkerLostError(
            f"A rollout worker died {LOST_WORKER_RETRIES + 1} times while playing episodes of "
            f"{self.config.env_id} (killed by the system, out of memory, or a crash inside the "
            "environment). The run stopped; its last checkpoint is intact. Check the memory "
            "available and the environment, then resume the run.")

    def _restart(self) -> None:
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.executor = self._start()

    def close(self) -> None:
        # Cancels what is queued and waits for the episodes in flight (each has its limit).
        self.executor.shutdown(wait=True, cancel_futures=True)

    def kill(self) -> None:
        """End the workers now; the episodes they play are lost."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        self.pids.kill()


class Pending:
    """Episodes being played in the background; `result()` waits for them."""

    def __init__(self, collect: Callable[[], list[list[Episode]]]) -> None:
        self._collect = collect
        self._result: list[list[Episode]] | None = None

    def result(self) -> list[list[Episode]]:
        if self._result is None:
            self._result = self._collect()
        return self._result


class Evaluator:
    """Evaluates jobs on `workers` processes (1: in this process). Use as a context manager.

    With more than one worker, `submit` plays measurement episodes on `workers − 1` background
    workers; serially, it plays them at once. An episode that takes longer than
    `episode_timeout` seconds (0: no limit) raises a RolloutError, as an environment that
    raises does.
    """

    def __init__(self, config: EnvConfig, workers: int = 0,
                 episode_timeout: float = RunConfig.episode_timeout) -> None:
        self.config, self.episode_timeout = config, episode_timeout
        self.workers = resolve_workers(workers)
        self._pool: _Pool | None = None
        self._background: _Pool | None = None
        if self.workers == 1:
            _init_worker(config, episode_timeout, worker_process=False)
        else:
            self._pool = _Pool(config, self.workers, episode_timeout)

    def __call__(self, jobs: Sequence[EvalJob]) -> list[list[Episode]]:
        """Episodes of each job, in the order of its seeds."""
        tasks = _flatten(jobs)
        if self._pool is None:
            return _regroup(jobs, self._play_here(tasks))
        return _regroup(jobs, self._pool.gather(self._pool.submit(tasks, 4 * self.workers)))

    def submit(self, jobs: Sequence[EvalJob]) -> Pending:
        """Start playing `jobs` without waiting; `Pending.result()` gives what `__call__` would."""
        tasks = _flatten(jobs)
        if self._pool is None:
            done = _regroup(jobs, self._play_here(tasks))
            return Pending(lambda: done)
        if self._background is None:
            self._background = _Pool(self.config, max(1, self.workers - 1), self.episode_timeout)
        background = self._background
        submitted = background.submit(tasks, len(tasks))  # one episode each: a stop waits for one
        return Pending(lambda: _regroup(jobs, background.gather(submitted)))

    def _play_here(self, tasks: list[Task]) -> list[Episode]:
        global _worker_timeout
        if _worker_config != self.config:
            _init_worker(self.config, self.episode_timeout, worker_process=False)
        _worker_timeout = self.episode_timeout
        return [_play(t) for t in tasks]

    def close(self, at_once: bool = False) -> None:
        """Release the workers: after the episodes in flight, or `at_once` (they are lost)."""
        for pool in (self._pool, self._background):
            if pool is not None and at_once:
                pool.kill()
            elif pool is not None:
                pool.close()
        self._pool = self._background = None

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, kind: type[BaseException] | None, *exc: object) -> None:
        self.close(at_once=kind is not None)  # an error or a second Ctrl-C: nothing to wait for
