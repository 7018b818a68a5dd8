"""Rollout throughput: BPS's evaluator against a bare Gymnasium step loop.

    python benchmarks/rollout_throughput.py [--task hopper] [--episodes 40]

The bare loop is gymnasium.make(...) stepped with the same linear policy's actions computed
inline; BPS plays the same episodes through `Evaluator` (serial, then 1..cores workers).
Reported: steps/s and the ratio to the bare loop (per worker for the parallel runs).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from bps.configure import make_config
from bps.envs import EvalJob, Evaluator, inspect_env, make_env
from bps.envs.evaluator import default_workers
from bps.policies import LinearPolicy, Normalizer


def bare_loop(config, theta, seeds) -> tuple[int, float]:
    env = make_env(config)
    spec = inspect_env(config)
    W = theta.reshape(spec.act_dim, spec.obs_dim)
    steps, start = 0, time.perf_counter()
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, r, term, trunc, _ = env.step(np.tanh(W @ obs))
            steps += 1
            done = term or trunc
    return steps, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--episodes", type=int, default=40)
    args = parser.parse_args()
    config = make_config("mpd", args.task).env
    spec = inspect_env(config)
    # a policy that survives the whole episode on most tasks: small weights
    theta = 0.05 * np.random.default_rng(0).standard_normal(spec.policy_dim)
    seeds = list(range(args.episodes))
    steps, bare = bare_loop(config, theta, seeds)
    print(f"{args.task}: bare gymnasium loop {steps / bare:,.0f} steps/s ({steps} steps)")
    policy = LinearPolicy(theta, Normalizer.identity(spec.obs_dim), spec.action_low, spec.action_high)
    for workers in range(1, default_workers() + 1):
        job = [EvalJob(policy, tuple(seeds * workers), record=True)]
        with Evaluator(config, workers) as evaluator:
            evaluator(job[:1])  # warm the workers
            start = time.perf_counter()
            eps = evaluator(job)[0]
            took = time.perf_counter() - start
        n = sum(e.length for e in eps)
        per_worker = n / took / workers
        print(f"  evaluator, {workers} worker(s): {n / took:,.0f} steps/s total, "
              f"{per_worker:,.0f} per worker = {per_worker / (steps / bare):.0%} of bare")


if __name__ == "__main__":
    main()
