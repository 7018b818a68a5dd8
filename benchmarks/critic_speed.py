"""Critic seconds, old against new, in one process: TD steps and validation.

    python benchmarks/critic_speed.py [--obs 11 --act 3 --critics 5 --hidden 64 --steps 200]

1. TD steps: the loop as it was before the tensor-resident replay (NumPy indices, NumPy
   gathers, a torch conversion and normalization per step) against `CriticEnsemble.train`
   with NumPy-drawn indices (`abs-cpu-v1`'s numbers) and with torch-drawn indices, at several
   batch sizes (transitions per second per critic).
2. Validation of one datum: R² predictions of a window of policies on their own states plus the
   advantage mean's setup, with every kept state and with a `--validation-states` sub-sample.
3. `q_mean` on one datum's validation rows (window x states, own and center actions) in blocks
   of `EVAL_ROWS` rows (what the code does) against one pass over all rows (as before the blocks),
   and whether the values are bit for bit the same.
Ratios are old / new time on the same machine and process (1 torch thread).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from collections.abc import Callable

import numpy as np
import torch

from bps.config import ABSConfig
from bps.critics import ensemble as ensemble_module
from bps.critics.advantage_mean import AdvantageMean
from bps.critics.ensemble import CriticEnsemble
from bps.critics.replay import ReplayBuffer
from bps.critics.state_sample import StateSample
from bps.critics.targets import TDBatch, TDProblem
from bps.critics.validation import predict_returns
from bps.envs.rollout import Transitions
from bps.policies import Normalizer
from bps.policies.torch_form import PolicyForm


def seconds(fn: Callable[[], object], repeat: int = 3) -> float:
    """The best of `repeat` timings (the machine is shared; the minimum is the least disturbed)."""
    best = float("inf")
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def old_loop(ens: CriticEnsemble, arrays: list[np.ndarray], problem: TDProblem,
             settings: ABSConfig, steps: int, rng: np.random.Generator) -> None:
    """The TD loop before the rewrite: NumPy indices, gathers and conversions every step."""
    mu = torch.as_tensor(problem.policy.normalizer.shift, dtype=ens.dtype)
    sd = torch.as_tensor(problem.policy.normalizer.std, dtype=ens.dtype)
    theta = torch.as_tensor(problem.theta, dtype=ens.dtype)
    obs_a, act_a, rew_a, nxt_a, term_a = arrays
    ens.online.train()
    for _ in range(steps):
        index = rng.integers(0, len(rew_a), size=(ens.critics, settings.batch_size))
        obs = (torch.as_tensor(obs_a[index]) - mu) / sd
        nxt = (torch.as_tensor(nxt_a[index]) - mu) / sd
        batch = TDBatch(obs, torch.as_tensor(act_a[index]),
                        torch.as_tensor(rew_a[index]) / problem.reward_scale,
                        problem.gamma * (1.0 - torch.as_tensor(term_a[index])), nxt)
        ens.td_step(batch, theta, problem.policy, settings)
    ens.online.eval()


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--obs", type=int, default=11)
    p.add_argument("--act", type=int, default=3)
    p.add_argument("--critics", type=int, default=5)
    p.add_argument("--hidden", type=int, default=64)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--buffer", type=int, default=200_000)
    p.add_argument("--window", type=int, default=51)
    p.add_argument("--states", type=int, default=256)
    p.add_argument("--validation-states", type=int, default=64)
    args = p.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    n, o, a = args.buffer, args.obs, args.act
    arrays = [rng.standard_normal((n, o)).astype(np.float32),
              np.tanh(rng.standard_normal((n, a))).astype(np.float32),
              rng.random(n).astype(np.float32), rng.standard_normal((n, o)).astype(np.float32),
              (rng.random(n) < 0.01).astype(np.float32)]
    buffer = ReplayBuffer(o, a)
    buffer.add(Transitions(*arrays[:4], arrays[4] > 0), -np.ones(a), np.ones(a))
    normalizer = Normalizer.identity(o).update(rng.standard_normal((1000, o)))
    policy = PolicyForm(a, o, normalizer)
    problem = TDProblem(0.1 * rng.standard_normal(a * o), policy, 0.99, 270.0)

    print(f"obs {o}, act {a}, {args.critics} twin critics {args.hidden} wide, buffer {n}, "
          f"{args.steps} steps, 1 thread\n")
    print("| batch | old loop ms/step | numpy indices ms/step | torch indices ms/step "
          "| old / torch | transitions/s per critic (torch) |")
    print("|---|---|---|---|---|---|")
    for batch in (64, 128, 256, 512):
        times = []
        for path in ("old", "numpy", "torch"):
            ens = CriticEnsemble(args.critics, o, a, args.hidden, 0.01, 3e-4, seed=0)
            s = dataclasses.replace(ABSConfig(), batch_size=batch,
                                    minibatch_indices="torch" if path == "torch" else "numpy")
            step_rng = np.random.default_rng(1)
            if path == "old":
                def run(ens=ens, s=s, step_rng=step_rng) -> None:
                    old_loop(ens, arrays, problem, s, args.steps, step_rng)
            else:
                def run(ens=ens, s=s, step_rng=step_rng) -> None:
                    ens.train(args.steps, buffer, problem, s, step_rng)
            run()  # warm up (and fill the normalized cache)
            times.append(seconds(run) / args.steps * 1e3)
        print(f"| {batch} | {times[0]:.2f} | {times[1]:.2f} | {times[2]:.2f} | "
              f"{times[0] / times[2]:.2f}× | {batch / times[2] * 1e3:,.0f} |")

    ens = CriticEnsemble(args.critics, o, a, args.hidden, 0.01, 3e-4, seed=0)
    thetas = problem.theta + 0.01 * rng.standard_normal((args.window, a * o))
    full = [StateSample(rng.standard_normal((args.states, o)), np.full(args.states, 0.4))
            for _ in range(args.window)]
    part = [StateSample(s.states[: args.validation_states], s.weights[: args.validation_states]
                        * args.states / args.validation_states) for s in full]
    weights = np.full(args.critics, 1.0 / args.critics)

    def validate(samples: list[StateSample]) -> None:
        predict_returns(ens, thetas, samples, problem.theta, 0.5, policy)
        AdvantageMean(ens, weights, problem.theta, 0.5, full[-1], policy)

    t_full, t_part = seconds(lambda: validate(full)), seconds(lambda: validate(part))
    print(f"\nvalidation of one datum, window {args.window}: {args.states} states per policy "
          f"{t_full * 1e3:.1f} ms, {args.validation_states} states {t_part * 1e3:.1f} ms "
          f"({t_full / t_part:.2f}×)")

    rows = 2 * args.window * args.states
    x = torch.randn(rows, o + a, generator=torch.Generator().manual_seed(0))
    obs, actions = x[:, :o], x[:, o:]

    def one_pass() -> torch.Tensor:
        with torch.no_grad():
            q = ens.target(x[None].expand(2 * args.critics, -1, -1))
            return q.reshape(args.critics, 2, rows).mean(1)

    def blocks() -> torch.Tensor:
        with torch.no_grad():
            return ens.q_mean(obs, actions)

    t_one, t_blocks = seconds(one_pass, 10), seconds(blocks, 10)
    same = "bit for bit the same" if torch.equal(one_pass(), blocks()) else "DIFFERENT values"
    print(f"\nq_mean on {rows} rows: one pass {t_one * 1e3:.1f} ms, blocks of "
          f"{ensemble_module.EVAL_ROWS} {t_blocks * 1e3:.1f} ms ({t_one / t_blocks:.2f}×), {same}")


if __name__ == "__main__":
    main()
