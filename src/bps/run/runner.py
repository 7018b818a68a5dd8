"""The runner: owns the loop, environments, budget, evaluation, checkpoints and metrics.

The method only asks for episodes and is told their results. The runner counts every
learning episode against the budget, re-evaluates each iteration's candidates (the center
and its queries) on fresh episodes for the paper's best-so-far metric, and logs one JSON
object per iteration.

The re-evaluation is a measurement: nothing in learning depends on it. So it runs in the
background (`Evaluator.submit`) while the next iteration learns, and its record is written
when it is done; checkpoints wait for it, so a checkpoint never holds half an iteration.
"""

from __future__ import annotations

import dataclasses
import fcntl
import logging
import shutil
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from threadpoolctl import threadpool_limits

from bps.config import Config, FillsNewFields
from bps.envs.evaluator import EvalJob, Evaluator, Pending
from bps.envs.make import inspect_env
from bps.envs.seeds import EVALUATE, LEARN, episode_seed
from bps.errors import BPSError, CheckpointError, ConfigError
from bps.methods.base import Method, Metrics
from bps.methods.registry import get_method
from bps.policies.linear import LinearPolicy
from bps.run.checkpoint import CHECKPOINT_FILE, load_checkpoint, save_checkpoint
from bps.run.records import (
    BEST_POLICY,
    FINAL_POLICY,
    METRICS_FILE,
    MetricsWriter,
    read_config,
    write_config,
)
from bps.run.reevaluation import Estimate, select_candidates

log = logging.getLogger(__name__)

Record = dict[str, Any]
LOCK_FILE = ".lock"
RESUMABLE_CHANGES = {"episodes", "workers", "out", "checkpoint_every"}
"""RunConfig fields that may differ on --resume (they do not change the numbers)."""


class RunInterrupted(BPSError):
    """SIGTERM or Ctrl-C: a checkpoint was written and the run can be resumed."""


@dataclass
class RunState(FillsNewFields):
    """Everything besides the method that a resumed run needs to continue exactly."""

    method: Method
    episodes: int = 0
    eval_episodes: int = 0
    records: int = 0
    center: LinearPolicy | None = None
    candidates: list[LinearPolicy] = field(default_factory=list)
    estimates: list[Estimate] = field(default_factory=list)
    """The learning episodes' mean (return, objective) of each candidate."""
    policies_asked: int = 0
    best_return: float = -np.inf
    best_objective: float = -np.inf
    best_policy: LinearPolicy | None = None
    times: dict[str, float] = field(default_factory=dict)
    elapsed: float = 0.0
    finished: bool = False


@dataclass
class _Closing:
    """An iteration whose re-evaluation is still being played: its record waits for it."""

    record: Record
    candidates: list[LinearPolicy]
    pending: Pending
    score: Callable[[list[float]], Metrics]


def default_out(config: Config) -> Path:
    return Path("runs") / f"{config.method}-{config.task}-s{config.run.seed}"


def prepare_folder(folder: Path, resume: bool) -> bool:
    """Check the run folder can be used; returns True if this call created it."""
    if resume:
        if not (folder / CHECKPOINT_FILE).exists():
            raise CheckpointError(f"Cannot resume: {folder} has no checkpoint. Run without "
                                  "--resume to start a new run there.")
        return False
    if folder.exists() and any(folder.iterdir()):
        raise CheckpointError(
            f"The run folder {folder} already holds files. Pass --resume to continue that run, "
            "or choose another folder with --out.")
    created = not folder.exists()
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise CheckpointError(f"Cannot write to the run folder {folder}: {e.strerror}. Choose a "
                              "writable folder with --out.") from e
    return created


@contextmanager
def run_lock(folder: Path) -> Iterator[None]:
    """One process at a time per run folder: two writers would interleave metrics.jsonl."""
    with (folder / LOCK_FILE).open("a") as handle:
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError as e:
            raise CheckpointError(
                f"The run folder {folder} is in use by another BPS process. Wait for it to "
                "finish (or stop it), or use another --out.") from e
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _check_resume_config(stored: Config, given: Config) -> Config:
    diffs = []
    for section in dataclasses.fields(stored):
        a, b = getattr(stored, section.name), getattr(given, section.name)
        if section.name == "run":
            for f in dataclasses.fields(a):
                if f.name not in RESUMABLE_CHANGES and getattr(a, f.name) != getattr(b, f.name):
                    diffs.append(f"run.{f.name}")
        elif dataclasses.is_dataclass(a):
            diffs += [f"{section.name}.{f.name}" for f in dataclasses.fields(a)
                      if getattr(a, f.name) != getattr(b, f.name)]
        elif a != b:
            diffs.append(section.name)
    if diffs:
        raise ConfigError(
            f"--resume with options that differ from the stored run: {', '.join(diffs)}. "
            "A resumed run must use the options it started with (only run.episodes, "
            "run.workers and run.checkpoint_every may change).")
    return stored.replace(run=dataclasses.replace(
        stored.run, episodes=given.run.episodes, workers=given.run.workers,
        checkpoint_every=given.run.checkpoint_every))


class Runner:
    """Runs one configuration to its episode budget. `on_record` sees every logged record."""

    def __init__(self, config: Config, resume: bool = False,
                 on_record: Callable[[Record], None] | None = None) -> None:
        self.spec_method = get_method(config.method)
        config = self.spec_method.validate(config)
        self.folder = config.run.out or default_out(config)
        config = config.replace(run=dataclasses.replace(config.run, out=self.folder))
        self.env_spec = inspect_env(config.env)
        if resume:
            prepare_folder(self.folder, resume=True)
            stored = read_config(self.folder)
            config = _check_resume_config(stored, config)
            self.state: RunState = load_checkpoint(self.folder)
            if self.state.finished and config.run.episodes != stored.run.episodes:
                raise ConfigError(
                    f"The run in {self.folder} already finished at its budget of "
                    f"{stored.run.episodes} episodes; a finished run cannot be given another "
                    f"budget (its last, unplayed request was already drawn). Start a new run "
                    f"with --episodes {config.run.episodes} in another --out folder: the same "
                    "seed replays the same first episodes.")
            self.created = False
        else:
            self.created = prepare_folder(self.folder, resume=False)
            method = self.spec_method.build(config, self.env_spec, config.run.seed)
            self.state = RunState(method)
        self.config = config
        self.on_record = on_record
        self._stop: str | None = None
        self._closing: _Closing | None = None

    # --- the loop ------------------------------------------------------------------------
    def run(self) -> RunState:
        with run_lock(self.folder):
            return self._run_locked()

    def _run_locked(self) -> RunState:
        write_config(self.folder, self.config)  # on --resume too: it may change the budget
        if not self.state.records:
            save_checkpoint(self.folder, self.state)  # a folder with a config is resumable
        writer = MetricsWriter(self.folder, keep=self.state.records)
        previous = {}
        if threading.current_thread() is threading.main_thread():
            previous = {s: signal.signal(s, self._request_stop)
                        for s in (signal.SIGINT, signal.SIGTERM)}
        try:
            with Evaluator(self.config.env, self.config.run.workers) as evaluator, \
                    threadpool_limits(limits=1, user_api="blas"):  # small GP algebra: see optim
                while not self.state.finished:
                    self._step(evaluator, writer)
                    if self._stop:
                        self._checkpoint(writer)
                        raise RunInterrupted(
                            f"Stopped by {self._stop}; checkpoint written to {self.folder}. "
                            f"Resume with: bps run {self.config.method} {self.config.task} "
                            f"--out {self.folder} --resume")
        except BPSError:
            if self.created and self.state.records == 0:
                shutil.rmtree(self.folder, ignore_errors=True)
            raise
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
        self._finish()
        return self.state

    def _request_stop(self, signum: int, frame: object) -> None:
        if self._stop is not None:  # a second Ctrl-C / SIGTERM: stop now, the last checkpoint stands
            raise KeyboardInterrupt
        self._stop = signal.Signals(signum).name

    def _step(self, evaluator: Evaluator, writer: MetricsWriter) -> None:
        s, method, run = self.state, self.state.method, self.config.run
        start = time.perf_counter()
        if s.center is None:
            s.center = method.center
        iteration = method.iteration
        request = method.ask()
        cost = len(request.policies) * request.episodes
        if s.episodes + cost > run.episodes:
            if s.candidates or s.times:
                self._close_iteration(evaluator, writer, iteration, {"partial": 1.0}, start)
            s.finished = True
            self._checkpoint(writer)
            return
        jobs = [EvalJob(p, tuple(episode_seed(run.seed, LEARN, iteration, s.policies_asked + i, e)
                                 for e in range(request.episodes)))
                for i, p in enumerate(request.policies)]
        sim_start = time.perf_counter()
        results = evaluator(jobs)
        self._add_time("time/simulation", time.perf_counter() - sim_start)
        s.episodes += cost
        s.policies_asked += len(request.policies)
        if not request.plays_center:
            s.candidates.extend(request.policies)
            s.estimates.extend(Estimate(float(np.mean([e.ret for e in g])),
                                        float(np.mean([e.objective for e in g]))) for g in results)
        metrics = method.tell(results)
        self._add_time("time/loop", time.perf_counter() - start)
        if request.ends_iteration:
            self._close_iteration(evaluator, writer, iteration, metrics, None)
            if method.iteration % run.checkpoint_every == 0:
                self._checkpoint(writer)

    def _checkpoint(self, writer: MetricsWriter) -> None:
        """Write the checkpoint once the re-evaluation in flight has given its record."""
        wait = time.perf_counter()
        self._finish_closing(writer)
        self._add_time("time/evaluation", time.perf_counter() - wait)  # the next iteration's
        save_checkpoint(self.folder, self.state)

    def _close_iteration(self, evaluator: Evaluator, writer: MetricsWriter, iteration: int,
                         metrics: Record, start: float | None) -> None:
        """Log the iteration's times, and start the re-evaluation of its candidates (the center
        first); the record is written when the previous one is and this one's episodes are in."""
        s, run = self.state, self.config.run
        eval_start = time.perf_counter()
        self._finish_closing(writer)  # its best-so-far decides which candidates are worth playing
        assert s.center is not None
        chosen = select_candidates(run.eval_candidates, s.estimates, s.best_return,
                                   s.best_objective, run.eval_margin)
        candidates = [s.center] + [s.candidates[i] for i in chosen]
        jobs = [EvalJob(p, tuple(episode_seed(run.seed, EVALUATE, iteration, i, e)
                                 for e in range(run.eval_episodes)), record=False)
                for i, p in zip([0, *[i + 1 for i in chosen]], candidates, strict=True)]
        pending = evaluator.submit(jobs)
        score = s.method.evaluation_scorer(candidates)
        s.eval_episodes += len(jobs) * run.eval_episodes
        self._add_time("time/evaluation", time.perf_counter() - eval_start)
        if start is not None:
            self._add_time("time/loop", time.perf_counter() - start)
        times = self._split_times(metrics)
        s.elapsed += times["time/total"]
        record = {"iteration": iteration, "episodes": s.episodes, "eval_episodes": s.eval_episodes,
                  **{k: v for k, v in metrics.items() if not k.startswith("time/")},
                  "eval/candidates": float(len(candidates)),
                  **times, "time/elapsed": s.elapsed}
        self._closing = _Closing(record, candidates, pending, score)
        s.center, s.candidates, s.estimates, s.policies_asked, s.times = None, [], [], 0, {}

    def _finish_closing(self, writer: MetricsWriter) -> None:
        """Wait for the re-evaluation in flight, update the best so far and write its record."""
        closing, s = self._closing, self.state
        if closing is None:
            return
        results = closing.pending.result()
        self._closing = None
        returns = [float(np.mean([e.ret for e in g])) for g in results]
        objectives = [float(np.mean([e.objective for e in g])) for g in results]
        best = int(np.argmax(returns))
        if returns[best] > s.best_return:
            s.best_return, s.best_policy = returns[best], closing.candidates[best]
        s.best_objective = max(s.best_objective, max(objectives))
        times = {k: v for k, v in closing.record.items() if k.startswith("time/")}
        rest = {k: v for k, v in closing.record.items() if not k.startswith("time/")}
        record = {**{k: rest[k] for k in ("iteration", "episodes", "eval_episodes")},
                  "best_return": s.best_return, "best_objective": s.best_objective,
                  "center_return": returns[0], "center_objective": objectives[0],
                  **{k: v for k, v in rest.items() if k not in ("iteration", "episodes",
                                                                 "eval_episodes")},
                  **closing.score(objectives), **times}
        writer.write(record)
        s.records += 1
        if self.on_record is not None:
            self.on_record(record)

    def _split_times(self, metrics: Record) -> dict[str, float]:
        """Wall-clock split of the iteration: simulation / GP fit / acquisition / ... / other."""
        t = self.state.times
        total = t.get("time/loop", 0.0) + t.get("time/evaluation", 0.0)
        parts = {"time/simulation": t.get("time/simulation", 0.0),
                 "time/evaluation": t.get("time/evaluation", 0.0),
                 **{k: float(v) for k, v in metrics.items() if k.startswith("time/")}}
        parts["time/other"] = max(total - sum(parts.values()), 0.0)
        parts["time/total"] = total
        return parts

    def _add_time(self, key: str, seconds: float) -> None:
        self.state.times[key] = self.state.times.get(key, 0.0) + seconds

    def _finish(self) -> None:
        s, meta = self.state, {"env_id": self.config.env.env_id, "task": self.config.task,
                               "method": self.config.method}
        s.method.center.save(self.folder / FINAL_POLICY, **meta)
        (s.best_policy or s.method.center).save(self.folder / BEST_POLICY, **meta)
        log.info("run finished: %d episodes, best return %.1f", s.episodes, s.best_return)


def run(config: Config, resume: bool = False,
        on_record: Callable[[Record], None] | None = None) -> Path:
    """Run `config` to its budget (or resume it); returns the run folder."""
    runner = Runner(config, resume=resume, on_record=on_record)
    runner.run()
    return runner.folder


__all__ = ["METRICS_FILE", "RunInterrupted", "RunState", "Runner", "run"]
