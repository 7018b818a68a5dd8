"""Which of an iteration's candidates the runner re-evaluates for the best-so-far metric, and
with how many fresh episodes.

The paper's metric is the best return found so far over every center and query, each measured
on E fresh episodes (ALGORITHM §9). The center always gets its E episodes (its return is what a
user deploys). A query can only move the curve if its E-episode fresh mean beats the best so
far, and its learning episodes already estimate that mean. "screened" plays a query's fresh
episodes in two rounds and stops where the query can no longer move the curve:

    round 1   a query whose learning estimate could still reach the best so far plays 1 fresh
              episode (with the center's E);
    round 2   a query that could still reach it, given that episode, plays the other E − 1.

"Could still reach" is a one-sided test at z standard deviations of the predictive distribution
of the E-episode mean, with σ̂ the pooled spread of recent fresh E-episode groups: a query whose
E-episode mean would beat the best so far is skipped with probability at most Φ(−z) (2.3 % at
z = 2) under normal episode noise. A played query's episodes have the seeds they would have
under "all", so a screened curve never lies above the paper's, and equals it where nothing
that would have moved it was skipped. "all" is the paper's schedule, "centers" measures the
centers only (not the paper's metric).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bps.config import EvalSchedule
from bps.envs.rollout import Episode

Schedule = EvalSchedule
NOISE_GROUPS = 20
"""Fresh groups pooled into σ̂: the most recent, whose policies are nearest today's."""


class Estimate(NamedTuple):
    """A candidate's mean undiscounted return and objective over `episodes` episodes."""

    ret: float
    objective: float
    episodes: int = 1

    @classmethod
    def of(cls, episodes: list[Episode]) -> Estimate:
        return cls(float(np.mean([e.ret for e in episodes])),
                   float(np.mean([e.objective for e in episodes])), len(episodes))


class Noise(NamedTuple):
    """σ̂ of one episode's return and objective, pooled over recent fresh groups."""

    ret: float
    objective: float

    @classmethod
    def pooled(cls, variances: list[tuple[float, float]]) -> Noise | None:
        """From the within-group variances (return, objective) of recent groups; None before any."""
        if not variances:
            return None
        recent = np.array(variances[-NOISE_GROUPS:])
        return cls(*np.sqrt(recent.mean(0)).tolist())


def group_variance(episodes: list[Episode]) -> tuple[float, float]:
    """The sample variances (ddof 1) of a fresh group's returns and objectives."""
    return (float(np.var([e.ret for e in episodes], ddof=1)),
            float(np.var([e.objective for e in episodes], ddof=1)))


def could_reach(learned: Estimate, fresh: list[Episode], best: tuple[float, float],
                noise: Noise | None, z: float, full: int) -> bool:
    """Whether the candidate's `full`-episode fresh mean could still beat `best` (return,
    objective) in either, given its learning estimate and the `fresh` episodes it played."""
    if noise is None:
        return True  # nothing to judge the spread by yet
    k, m = len(fresh), learned.episodes
    for i, (mean, sigma, bar) in enumerate(((learned.ret, noise.ret, best[0]),
                                            (learned.objective, noise.objective, best[1]))):
        if not math.isfinite(bar):
            return True
        played = sum(e.objective if i else e.ret for e in fresh)
        combined = (m * mean + played) / (m + k)
        expected = (played + (full - k) * combined) / full
        sd = (full - k) / full * sigma * math.sqrt(1 / (full - k) + 1 / (m + k))
        if expected + z * sd >= bar:
            return True
    return False


def first_round(schedule: Schedule, estimates: list[Estimate], best: tuple[float, float],
                noise: Noise | None, z: float, full: int) -> list[int]:
    """Fresh episodes each query plays in the first round, beside the center's `full`. Before
    any best exists the screened queries wait for the center's (second round)."""
    if schedule == "all":
        return [full] * len(estimates)
    if schedule == "centers" or not math.isfinite(best[0]):
        return [0] * len(estimates)
    return [1 if could_reach(e, [], best, noise, z, full) else 0 for e in estimates]


def second_round(schedule: Schedule, estimates: list[Estimate], fresh: list[list[Episode]],
                 best: tuple[float, float], noise: Noise | None, z: float,
                 full: int) -> list[int]:
    """Fresh episodes each query plays in the second round, given the first round's `fresh`
    episodes and the best so far including this iteration's center."""
    if schedule != "screened":
        return [0] * len(estimates)
    return [full - len(f) if len(f) < full and could_reach(e, f, best, noise, z, full) else 0
            for e, f in zip(estimates, fresh, strict=True)]
