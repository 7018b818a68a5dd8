"""The learning episodes of one request: played by the evaluator with the seeds of the run, or,
for a request with the role SELF_PLAYED (deep RL), by the method itself, up to the budget."""

from __future__ import annotations

import time
from typing import NamedTuple

from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.rollout import Episode
from bps.envs.seeds import LEARN, episode_seed
from bps.methods.base import SELF_PLAYED, Method, Request


class Learned(NamedTuple):
    results: list[list[Episode]]
    """The episodes of each of the request's policies (one group if self-played)."""
    cost: int
    """Learning episodes played."""
    simulation: float
    """Seconds of environment stepping."""


def cut_by_budget(request: Request, left: int) -> bool:
    """The budget ends the request part way: a self-played request of more than `left`
    episodes (any other request is paid in full or not drawn)."""
    return request.role == SELF_PLAYED and request.episodes > left


def play_request(request: Request, method: Method, evaluator: Evaluator, seed: int,
                 iteration: int, first: int, left: int) -> Learned:
    """Play `request` of iteration `iteration`, its policies numbered from `first` in the
    iteration, with `left` learning episodes left in the budget."""
    if request.role == SELF_PLAYED:
        cost = min(request.episodes, left)
        played = method.play(cost)
        return Learned([played.episodes], cost, played.simulation)
    shared = method.shares_center_seeds(request)  # common random numbers: the center's seeds
    jobs = [EvalJob(p, tuple(episode_seed(seed, LEARN, iteration, 0 if shared else first + i, e)
                             for e in range(request.episodes)))
            for i, p in enumerate(request.policies)]
    start = time.perf_counter()
    results = evaluator(jobs)
    return Learned(results, len(request.policies) * request.episodes, time.perf_counter() - start)
