"""The runner: owns the loop, environments, budget, evaluation, checkpoints and metrics.

The method only asks for episodes and is told their results. The runner counts every
learning episode against the budget, re-evaluates each iteration's candidates (the center
and its queries) on fresh episodes for the paper's best-so-far metric, and logs one JSON
object per iteration.

The re-evaluation is a measurement: nothing in learning depends on it. So it runs in the
background (`bps.run.closing`) while the next iteration learns, and its record is written
when it is done. A checkpoint does not wait for it: it keeps the iteration that is still being
re-evaluated (`Closing`, with its episodes' seeds), and a resumed run plays those episodes again,
with the same numbers. Only the end of the run waits.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import signal
import threading
import time
from collections.abc import Callable
from contextlib import ExitStack
from pathlib import Path
from typing import Any

from threadpoolctl import threadpool_limits

from bps.config import Config, to_jsonable
from bps.envs.evaluator import Evaluator, check_workers_can_start
from bps.envs.make import inspect_env
from bps.errors import BPSError, ConfigError
from bps.methods.registry import get_method
from bps.policies.linear import LinearPolicy
from bps.processes import WorkerStartError
from bps.run.checkpoint import save_checkpoint
from bps.run.closing import Closer
from bps.run.folder import (
    check_new_folder,
    default_out,
    is_resumable,
    open_resumed,
    prepare_folder,
    remove_new_run,
    resume_config,
    run_lock,
)
from bps.run.learning import cut_by_budget, play_request
from bps.run.records import (
    BEST_POLICY,
    FINAL_POLICY,
    INIT_POLICY,
    METRICS_FILE,
    MetricsPrefix,
    MetricsWriter,
    resume_command,
    write_config,
    write_policy,
)
from bps.run.reevaluation import Estimate
from bps.run.run_state import Record, RunState
from bps.run.warm_start import start_policy

log = logging.getLogger(__name__)


class RunInterrupted(BPSError):
    """SIGTERM or Ctrl-C stopped the run; the message says whether and how it can resume."""


class Runner:
    """Runs one configuration to its episode budget. `on_record` sees every logged record.

    With `resume`, `config` must equal the stored one (except RESUMABLE_CHANGES) and the run
    continues from the folder's checkpoint: its method is built from the configuration and given
    the checkpoint's state, and metrics.jsonl is cut to the records the checkpoint counts.
    """

    def __init__(self, config: Config, resume: bool = False,
                 on_record: Callable[[Record], None] | None = None,
                 stop_signals: tuple[signal.Signals, ...] = (signal.SIGINT, signal.SIGTERM)
                 ) -> None:
        self.spec_method = get_method(config.method)
        config = self.spec_method.validate(config)
        check_workers_can_start(config.run.workers)  # before anything is made
        self.folder = config.run.out or default_out(config)
        config = config.replace(run=dataclasses.replace(config.run, out=self.folder))
        self.env_spec = inspect_env(config.env)
        self.resume = resume
        self.start: LinearPolicy | None = None
        self.extends = False  # a finished run given more episodes (--resume)
        self.was_finished = False  # a finished run resumed at its budget: nothing to play
        self._prefix: MetricsPrefix | None = None  # the checkpoint's, on --resume
        if resume:
            resumed = open_resumed(self.folder, config, lambda c: self.spec_method.build(
                c, self.env_spec, c.run.seed))
            config, self.state, self._prefix = resumed.config, resumed.state, resumed.metrics
            self.extends, self.was_finished = resumed.extends, resumed.was_finished
        else:
            check_new_folder(self.folder)
            self.start = start_policy(config, self.env_spec)  # --init-policy, else θ₀ = 0
            method = self.spec_method.build(config, self.env_spec, config.run.seed, self.start)
            self.state = RunState(method)
        self.config = config
        self.on_record = on_record
        self.stop_signals = stop_signals
        """The signals that make the run checkpoint and stop (a second one: stop at once)."""
        self._stop: str | None = None
        self._saved = (self.state.records, self.state.episodes) if resume else None
        """(records, episodes) of the checkpoint now in the folder."""
        self._started = False
        self.reached_target = False
        """The run stopped before its budget at run.target_return."""
        self._writer: MetricsWriter | None = None

    # --- the loop ------------------------------------------------------------------------
    def run(self) -> RunState:
        created = False if self.resume else prepare_folder(self.folder)
        try:
            with run_lock(self.folder), ExitStack() as sinks:
                if self.state.finished:  # resumed at its budget: the folder stays as it is
                    if not self.was_finished:  # it stopped before it wrote its policies
                        self._finish()
                    return self.state
                if self.config.run.tensorboard:
                    from bps.run.tensorboard import tensorboard_log

                    self.on_record = sinks.enter_context(
                        tensorboard_log(self.folder, self.state.records, then=self.on_record))
                return self._run_locked()
        except BaseException as e:
            # a budget below the first request is bad input, and so is a script that cannot
            # start worker processes: they leave no folder either
            kept = self.resume or (is_resumable(self.folder)
                                   and not isinstance(e, ConfigError | WorkerStartError))
            if not kept:
                remove_new_run(self.folder, created)  # a folder is resumable or gone
            if isinstance(e, KeyboardInterrupt):  # before or after the signal handlers' reign
                raise RunInterrupted(
                    f"Interrupted. {self._kept_folder()}" if kept else
                    f"Interrupted before the run folder {self.folder} held a checkpoint; it was "
                    "removed, so there is nothing to resume: start the run again.") from e
            if kept and self._started and isinstance(e, BPSError) \
                    and not isinstance(e, RunInterrupted):
                e.args = (f"{e} {self._kept_folder()}",)
            raise

    def _kept_folder(self) -> str:
        """What a failed run leaves behind, for the error message."""
        records, episodes = self._saved or (0, 0)
        when = (f"at {episodes} learning episodes ({records} logged iterations)" if episodes
                else "from before its first episode")
        return (f"The run folder {self.folder} keeps its checkpoint {when}: once the cause is "
                f"fixed, `{resume_command(self.folder)}` continues from there.")

    def _save(self) -> None:
        writer = self._writer
        assert writer is not None and writer.records == self.state.records
        writer.sync()
        save_checkpoint(self.folder, self.config, writer.prefix(), self.state.state_dict())
        self._saved = (self.state.records, self.state.episodes)

    def _run_locked(self) -> RunState:
        self._started = True
        write_config(self.folder, self.config)  # on --resume too: it may change the budget
        if self.start is not None:
            write_policy(self.folder / INIT_POLICY, self.start, **self._policy_metadata(),
                         source=str(self.config.run.init_policy))
        if self.extends:  # not finished any more: its policies are written at the new budget
            for name in (FINAL_POLICY, BEST_POLICY):
                (self.folder / name).unlink(missing_ok=True)
        writer = self._writer = MetricsWriter(self.folder, self._prefix)
        if not self.state.records:
            self._save()  # a folder with a config is resumable
        previous = {}
        if threading.current_thread() is threading.main_thread():
            previous = {s: signal.signal(s, self._request_stop) for s in self.stop_signals}
        try:
            with Evaluator(self.config.env, self.config.run.workers,
                           self.config.run.episode_timeout) as evaluator, \
                    threadpool_limits(limits=1, user_api="blas"):  # small GP algebra: see optim
                closer = Closer(self.state, self.config.run, evaluator, writer, self.on_record)
                while not self.state.finished:
                    self._step(evaluator, closer)
                    if self._stop and not self.state.finished:  # finished: write its policies
                        self._save()  # what is being re-evaluated is kept and played again
                        raise RunInterrupted(self._interrupted_message(self._stop))
        finally:
            for s, handler in previous.items():
                signal.signal(s, handler)
        self._finish()
        return self.state

    def _interrupted_message(self, by: str) -> str:
        s = self.state
        if s.records == 0:
            when = "during the first iteration (nothing logged yet)"
        else:
            when = f"after {s.records} logged iterations ({s.episodes} learning episodes)"
        return (f"Stopped by {by} {when}; checkpoint written to {self.folder}. Resume with: "
                f"{resume_command(self.folder)}")

    def _request_stop(self, signum: int, frame: object) -> None:
        if self._stop is not None:  # a second Ctrl-C / SIGTERM: stop now, the last checkpoint stands
            raise KeyboardInterrupt
        self._stop = signal.Signals(signum).name

    def _step(self, evaluator: Evaluator, closer: Closer) -> None:
        s, method, run = self.state, self.state.method, self.config.run
        start = time.perf_counter()
        if s.center is None:
            s.center = method.center
        iteration = method.iteration
        request = None
        if run.target_return is not None and s.best_return >= run.target_return:
            self.reached_target = True  # ends as at the budget: `bps resume` plays nothing more
            self._end(closer, iteration, start, drawn=False)
            return
        cost = method.upcoming_episodes()  # known before drawing the request: see _end
        if cost is None:
            request = method.ask()
            cost = len(request.policies) * request.episodes
        if s.episodes == 0 and cost > run.episodes:
            raise ConfigError(
                f"run.episodes={run.episodes} (--episodes) is below the first request of "
                f"{self.config.method}, which plays {cost} episodes: the run would end without "
                f"playing one. Raise --episodes to at least {cost}.")
        if s.episodes + cost > run.episodes:
            self._end(closer, iteration, start, drawn=request is not None)
            return
        if request is None:
            request = method.ask()
        cut = cut_by_budget(request, run.episodes - s.episodes)  # deep RL, at the budget
        if cut:  # the checkpoint stays before it, as before a partial iteration (_end)
            self._save()
        results, cost, simulation = play_request(request, method, evaluator, run.seed, iteration,
                                                 s.policies_asked, run.episodes - s.episodes)
        s.add_time("time/simulation", simulation)
        s.episodes += cost
        s.env_steps += sum(e.length for group in results for e in group)
        s.policies_asked += len(request.policies)
        if not request.plays_center:
            s.candidates.extend(request.policies)
            s.estimates.extend(Estimate.of(g) for g in results)
        metrics = method.tell(results)
        if request.plays_center:  # the center the iteration goes on from (--bo.take-back)
            s.center = method.center
        s.add_time("time/loop", time.perf_counter() - start)
        if cut:
            closer.close(iteration, {**metrics, "partial": 1.0}, None)
            s.finished = True
            closer.finish(last=True)
        elif request.ends_iteration:
            closer.close(iteration, metrics, None)
            if method.iteration % run.checkpoint_every == 0:
                self._save()  # with the iteration being re-evaluated, if any: no waiting

    def _end(self, closer: Closer, iteration: int, start: float, drawn: bool) -> None:
        """The budget cannot pay for the next request: close the iteration part way and finish.
        If the request was not `drawn`, the checkpoint is the state before that closing, so a
        larger budget (`bps resume RUN --episodes N`) goes on exactly as if the run had had it
        from the start, and the same budget closes it again with the same numbers."""
        s = self.state
        if not drawn:
            self._save()
        if s.candidates or s.times:
            closer.close(iteration, {"partial": 1.0, **s.method.time_so_far()}, start)
        s.finished = True
        closer.finish(last=True)
        if drawn:
            self._save()

    def _policy_metadata(self) -> dict[str, str]:
        return {"env_id": self.config.env.env_id, "task": self.config.task,
                "method": self.config.method,  # env: see bps.run.load
                "env": json.dumps(to_jsonable(self.config.env))}

    def _finish(self) -> None:
        s, meta = self.state, self._policy_metadata()
        write_policy(self.folder / FINAL_POLICY, s.method.center, **meta)
        write_policy(self.folder / BEST_POLICY, s.best_policy or s.method.center, **meta)
        log.info("run finished: %d episodes, best return %.1f", s.episodes, s.best_return)


def run(config: Config, resume: bool = False,
        on_record: Callable[[Record], None] | None = None) -> Path:
    """Run `config` to its budget (or resume it); returns the run folder."""
    runner = Runner(config, resume=resume, on_record=on_record)
    runner.run()
    return runner.folder


def resume(folder: Path, trust_env_entry_point: bool = False,
           on_record: Callable[[Record], None] | None = None, **run_changes: Any) -> Path:
    """Continue the run in `folder` from its checkpoint with its stored options (`bps resume`)."""
    config = resume_config(folder, trust_env_entry_point, **run_changes)
    Runner(config, resume=True, on_record=on_record).run()
    return folder


__all__ = ["METRICS_FILE", "RunInterrupted", "RunState", "Runner", "resume", "resume_config",
           "run"]
