"""Closing an iteration: its candidates re-evaluated on fresh episodes for the best-so-far
metric, and its record.

The re-evaluation is a measurement: nothing in learning depends on it. So it runs in the
background (`Evaluator.submit`) while the next iteration learns, and the record is written when
its episodes are in. Which candidates get how many episodes is the schedule's
(`bps.run.reevaluation`); the iteration in flight is the run state's `closing`, which a
checkpoint keeps with its episodes' seeds.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from bps.config import RunConfig
from bps.envs.evaluator import EvalJob, Evaluator, Pending
from bps.envs.rollout import Episode
from bps.envs.seeds import EVALUATE, episode_seed
from bps.policies.saved import Policy
from bps.run.records import MetricsWriter
from bps.run.reevaluation import NOISE_GROUPS, Estimate, Noise, first_round, group_variance, second_round
from bps.run.run_state import Closing, Record, RunState
from bps.run.summary import split_times


class Closer:
    """Closes the iterations of one run: `close` starts an iteration's re-evaluation, `finish`
    waits for the one in flight, updates the best so far and writes its record (to `writer`,
    then to `on_record`). A run resumed while an iteration was being re-evaluated plays its
    episodes again, with the same seeds, from the start."""

    def __init__(self, state: RunState, run: RunConfig, evaluator: Evaluator,
                 writer: MetricsWriter, on_record: Callable[[Record], None] | None = None) -> None:
        self.state, self.run, self.evaluator = state, run, evaluator
        self.writer, self.on_record = writer, on_record
        self._pending: Pending | None = None  # the episodes of state.closing, being played
        if state.closing is not None:  # resumed while it was being re-evaluated
            self._pending = evaluator.submit(state.closing.jobs)

    def close(self, iteration: int, metrics: Record, start: float | None) -> None:
        """Log the iteration's times, and start the re-evaluation of its candidates (the center
        first, then the queries the schedule plays in its first round); the record is written
        when the previous one is and this one's episodes are in."""
        s, run = self.state, self.run
        eval_start = time.perf_counter()
        self.finish()  # its best so far screens this one's queries
        assert s.center is not None
        counts = first_round(run.eval_candidates, s.estimates, (s.best_return, s.best_objective),
                             Noise.pooled(s.noise), run.eval_z, run.eval_episodes)
        candidates = [s.center, *s.candidates]
        played = [(0, run.eval_episodes)] + [(i + 1, n) for i, n in enumerate(counts) if n]
        jobs = [self._eval_job(iteration, candidates[i], i, 0, n) for i, n in played]
        self._pending = self.evaluator.submit(jobs)
        s.add_time("time/evaluation", time.perf_counter() - eval_start)
        if start is not None:
            s.add_time("time/loop", time.perf_counter() - start)
        times = split_times(s.times, metrics)
        s.elapsed += times["time/total"]
        head = {"iteration": iteration, "episodes": s.episodes, "env_steps": s.env_steps}
        rest = {k: v for k, v in metrics.items() if not k.startswith("time/")}
        s.closing = Closing(head, rest, {**times, "time/elapsed": s.elapsed}, candidates,
                            s.estimates, [i for i, _ in played], jobs)
        s.center, s.candidates, s.estimates, s.policies_asked, s.times = None, [], [], 0, {}

    def _eval_job(self, iteration: int, policy: Policy, index: int, first: int,
                  stop: int) -> EvalJob:
        """Fresh episodes `first` .. `stop` − 1 of candidate `index` (0: the center): the seeds
        do not depend on the schedule, so every schedule measures a candidate alike."""
        seed = self.run.seed
        return EvalJob(policy, tuple(episode_seed(seed, EVALUATE, iteration, index, e)
                                     for e in range(first, stop)), record=False)

    def finish(self, last: bool = False) -> None:
        """Wait for the re-evaluation in flight, play the screened queries' second round, update
        the best so far and write its record. The `last` wait, at the end of the run, counts in
        that record's own evaluation time (other waits count in the iteration under way)."""
        s, run = self.state, self.run
        closing, pending = s.closing, self._pending
        if closing is None:
            return
        assert pending is not None, "a closing iteration's episodes are submitted with it"
        wait = time.perf_counter()
        fresh: list[list[Episode]] = [[] for _ in closing.candidates]
        for i, group in zip(closing.played, pending.result(), strict=True):
            fresh[i] = list(group)
        full = run.eval_episodes
        center = Estimate.of(fresh[0])
        if full > 1:
            s.noise.append(group_variance(fresh[0]))
        bar = (max(s.best_return, center.ret), max(s.best_objective, center.objective))
        more = second_round(run.eval_candidates, closing.estimates, fresh[1:], bar,
                            Noise.pooled(s.noise), run.eval_z, full)
        second = [(i + 1, n) for i, n in enumerate(more) if n]
        if second:
            jobs = [self._eval_job(closing.head["iteration"], closing.candidates[i], i, full - n,
                                   full) for i, n in second]
            for (i, _), group in zip(second, self.evaluator(jobs), strict=True):
                fresh[i] += group
                if full > 1:
                    s.noise.append(group_variance(fresh[i]))
        del s.noise[:-NOISE_GROUPS]
        if last:
            waited = time.perf_counter() - wait
            s.elapsed += waited
            for key in ("time/evaluation", "time/total"):
                closing.times[key] = closing.times.get(key, 0.0) + waited
            closing.times["time/elapsed"] = s.elapsed
        s.closing, self._pending = None, None
        measured = [i for i, f in enumerate(fresh) if len(f) == full]
        estimates = [Estimate.of(fresh[i]) for i in measured]
        best = int(np.argmax([f.ret for f in estimates]))
        if estimates[best].ret > s.best_return:
            s.best_return, s.best_policy = estimates[best].ret, closing.candidates[measured[best]]
        s.best_objective = max(s.best_objective, max(f.objective for f in estimates))
        episodes = sum(len(f) for f in fresh)
        s.eval_episodes += episodes
        record = {**closing.head, "eval_episodes": s.eval_episodes, "best_return": s.best_return,
                  "best_objective": s.best_objective, "center_return": center.ret,
                  "center_objective": center.objective, **closing.metrics,
                  "eval/candidates": float(len(measured)), "eval/episodes": float(episodes),
                  **closing.times}
        self.writer.write(record)
        s.records += 1
        if self.on_record is not None:
            self.on_record(record)
