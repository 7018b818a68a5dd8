"""Evaluating saved policies on fresh episodes (`bps evaluate`)."""

from __future__ import annotations

from pathlib import Path
from typing import NamedTuple

import numpy as np

from bps.envs.evaluator import EvalJob, Evaluator
from bps.envs.make import inspect_env, require_trusted_env
from bps.envs.seeds import DEPLOY, episode_seed
from bps.errors import CheckpointError, ConfigError
from bps.policies.mlp import MLPPolicy
from bps.run import files
from bps.run.records import read_config, read_policy, resume_command


class EvaluationStats(NamedTuple):
    mean_return: float
    std_return: float
    mean_objective: float
    mean_length: float
    episodes: int


def evaluate_run(folder: Path, episodes: int, seed: int = 0, workers: int = 0,
                 trust_env_entry_point: bool = False) -> dict[str, EvaluationStats]:
    """Fresh-episode statistics of the run's `final` and `best` policies.

    The environment comes from the folder's config.json; an entry point (`module:attr`) there
    is refused unless `trust_env_entry_point` (making it runs that module's code).
    """
    for name, value, low in (("--episodes", episodes, 1), ("--seed", seed, 0),
                             ("--workers", workers, 0)):
        if isinstance(value, bool) or not isinstance(value, int) or value < low:
            raise ConfigError(f"bps evaluate {name} must be a whole number ≥ {low}, got "
                              f"{value!r}; e.g. {name} {max(low, 10 if low else 0)}.")
    config = read_config(folder)
    require_trusted_env(config.env, folder, trust_env_entry_point)
    policies = {}
    for name in ("final", "best"):
        path = folder / f"{name}_policy.npz"
        if not files.check_regular(path):
            raise CheckpointError(f"{path} is missing: the run has not finished. Finish it with "
                                  f"`{resume_command(folder)}`.")
        policies[name] = read_policy(path)[0]
    spec = inspect_env(config.env)
    for name, policy in policies.items():
        if (policy.obs_dim, policy.act_dim) != (spec.obs_dim, spec.act_dim):
            raise CheckpointError(
                f"{folder / f'{name}_policy.npz'} maps {policy.obs_dim} observations to "
                f"{policy.act_dim} actions, but the folder's environment {config.env.env_id} "
                f"has {spec.obs_dim} and {spec.act_dim}: the policy file does not belong to "
                "this run folder. Restore the folder's own policy files, or rerun the run.")
        if isinstance(policy, MLPPolicy) and policy.hidden != config.deeprl.net_arch:
            raise CheckpointError(
                f"{folder / f'{name}_policy.npz'} is an actor with hidden layers "
                f"{policy.hidden}, but the folder's run trained {config.deeprl.net_arch} "
                "(--deeprl.net-arch): the policy file does not belong to this run folder. "
                "Restore the folder's own policy files, or rerun the run.")
    jobs = [EvalJob(p, tuple(episode_seed(seed, DEPLOY, 0, i, e) for e in range(episodes)), False)
            for i, p in enumerate(policies.values())]
    with Evaluator(config.env, workers, config.run.episode_timeout) as evaluator:
        results = evaluator(jobs)
    return {name: EvaluationStats(float(np.mean([e.ret for e in g])), float(np.std([e.ret for e in g])),
                                  float(np.mean([e.objective for e in g])),
                                  float(np.mean([e.length for e in g])), len(g))
            for name, g in zip(policies, results, strict=True)}
