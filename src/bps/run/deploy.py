"""Evaluating saved policies on fresh episodes (`bps evaluate`)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.seeds import DEPLOY, episode_seed
from bps.errors import CheckpointError
from bps.policies.linear import LinearPolicy
from bps.run.records import read_config


class EvaluationStats(NamedTuple):
    mean_return: float
    std_return: float
    mean_objective: float
    mean_length: float
    episodes: int


def evaluate_run(folder: Path, episodes: int, seed: int = 0,
                 workers: int = 0) -> dict[str, EvaluationStats]:
    """Fresh-episode statistics of the run's `final` and `best` policies."""
    config = read_config(folder)
    policies = {}
    for name in ("final", "best"):
        path = folder / f"{name}_policy.npz"
        if not path.exists():
            raise CheckpointError(f"{path} is missing: the run has not finished. Resume it with "
                                  f"`bps run {config.method} {config.task} --out {folder} --resume`.")
        policies[name] = LinearPolicy.load(path)[0]
    jobs = [EvalJob(p, tuple(episode_seed(seed, DEPLOY, 0, i, e) for e in range(episodes)), False)
            for i, p in enumerate(policies.values())]
    with Evaluator(config.env, workers) as evaluator:
        results = evaluator(jobs)
    return {name: EvaluationStats(float(np.mean([e.ret for e in g])), float(np.std([e.ret for e in g])),
                                  float(np.mean([e.objective for e in g])),
                                  float(np.mean([e.length for e in g])), len(g))
            for name, g in zip(policies, results, strict=True)}
