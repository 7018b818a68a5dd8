"""Plays batches of (policy, episode seeds), serially or over worker processes.

Every episode carries its own seed, so serial and parallel evaluation give identical numbers.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import signal
from collections.abc import Sequence
from typing import Any, NamedTuple

from bps.config import EnvConfig
from bps.envs.make import make_env
from bps.envs.rollout import Episode, play_episode
from bps.policies.linear import LinearPolicy


class EvalJob(NamedTuple):
    """Play `policy` once per seed; keep transitions when `record` (learning episodes)."""

    policy: LinearPolicy
    seeds: tuple[int, ...]
    record: bool = True


_worker_env: Any = None
_worker_config: EnvConfig | None = None


def _init_worker(config: EnvConfig, worker_process: bool = True) -> None:
    global _worker_env, _worker_config
    if worker_process:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C and checkpoints
    _worker_config = config
    _worker_env = make_env(config)


def _play(task: tuple[LinearPolicy, int, bool]) -> Episode:
    policy, seed, record = task
    assert _worker_config is not None
    c = _worker_config
    return play_episode(_worker_env, policy, seed, c.gamma, c.reward_scale, c.survival_bonus, record)


def default_workers() -> int:
    if hasattr(os, "sched_getaffinity"):
        return max(1, len(os.sched_getaffinity(0)))
    return os.cpu_count() or 1


class Evaluator:
    """Evaluates jobs on `workers` processes (1: in this process). Use as a context manager."""

    def __init__(self, config: EnvConfig, workers: int = 0) -> None:
        self.config = config
        self.workers = workers if workers > 0 else default_workers()
        self._pool: Any = None
        if self.workers == 1:
            _init_worker(config, worker_process=False)
        else:
            self._pool = mp.get_context("forkserver").Pool(
                self.workers, initializer=_init_worker, initargs=(config,))

    def __call__(self, jobs: Sequence[EvalJob]) -> list[list[Episode]]:
        """Episodes of each job, in the order of its seeds."""
        tasks = [(job.policy, seed, job.record) for job in jobs for seed in job.seeds]
        if self._pool is None:
            if _worker_config != self.config:
                _init_worker(self.config, worker_process=False)
            flat = [_play(t) for t in tasks]
        else:
            chunk = max(1, len(tasks) // (4 * self.workers))
            flat = self._pool.map(_play, tasks, chunksize=chunk)
        out, i = [], 0
        for job in jobs:
            out.append(flat[i : i + len(job.seeds)])
            i += len(job.seeds)
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.terminate()
            self._pool.join()
            self._pool = None

    def __enter__(self) -> Evaluator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
