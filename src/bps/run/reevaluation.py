"""Which of an iteration's candidates the runner re-evaluates for the best-so-far metric.

The paper's metric is the best return found so far over every center and query, each measured
on fresh episodes (ALGORITHM §9). The center is always re-evaluated (its return is what a user
deploys). Re-evaluating a query can only change the curve if its fresh return beats the best so
far, and its learning episodes already estimate that return: "promising" skips the queries whose
learning estimate lies more than a margin below the best so far, in return and in objective.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bps.config import EvalSchedule
from bps.envs.rollout import Episode

Schedule = EvalSchedule


class Estimate(NamedTuple):
    """A candidate's mean undiscounted return and objective over its learning episodes."""

    ret: float
    objective: float

    @classmethod
    def of(cls, episodes: list[Episode]) -> Estimate:
        return cls(float(np.mean([e.ret for e in episodes])),
                   float(np.mean([e.objective for e in episodes])))


def select_candidates(schedule: Schedule, estimates: list[Estimate], best_return: float,
                      best_objective: float, margin: float) -> list[int]:
    """Indices of the queries to re-evaluate (besides the center).

    "promising" keeps a query whose learning return is within `margin`·|best return| of the best
    return so far, or whose learning objective is within `margin`·|best objective| of the best
    objective. Before anything was measured (iteration 0's design), the best of this
    iteration's own learning estimates takes the place of the best so far.
    """
    if schedule == "all":
        return list(range(len(estimates)))
    if schedule == "centers" or not estimates:
        return []
    if not np.isfinite(best_return):
        best_return = max(e.ret for e in estimates)
    if not np.isfinite(best_objective):
        best_objective = max(e.objective for e in estimates)
    ret_floor = best_return - margin * abs(best_return)
    objective_floor = best_objective - margin * abs(best_objective)
    return [i for i, e in enumerate(estimates)
            if e.ret >= ret_floor or e.objective >= objective_floor]
