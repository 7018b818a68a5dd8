"""Time of one TD step of the whole critic ensemble against width, batch and threads.

    python benchmarks/critic_speed.py [--obs 11 --act 3 --critics 5 --steps 100]
"""

from __future__ import annotations

import argparse
import time
from functools import partial

import numpy as np
import torch

from bps.critics.ensemble import CriticEnsemble
from bps.critics.replay import ReplayBuffer
from bps.envs.rollout import Transitions


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("--obs", type=int, default=11)
    p.add_argument("--act", type=int, default=3)
    p.add_argument("--critics", type=int, default=5)
    p.add_argument("--steps", type=int, default=100)
    args = p.parse_args()
    rng = np.random.default_rng(0)
    n, o, a = 20_000, args.obs, args.act
    buffer = ReplayBuffer(o, a)
    buffer.add(Transitions(rng.standard_normal((n, o)), np.tanh(rng.standard_normal((n, a))),
                           rng.random(n), rng.standard_normal((n, o)), rng.random(n) < 0.01),
               -np.ones(a), np.ones(a))
    W = rng.standard_normal((a, o))
    print("| width | batch | threads | ms per TD step |")
    print("|---|---|---|---|")
    for threads in (1, 2):
        torch.set_num_threads(threads)
        for width in (32, 64, 128, 256):
            for batch in (64, 256):
                ens = CriticEnsemble(args.critics, o, a, width, 0.01, 3e-4, seed=0)
                train = partial(ens.train, buffer=buffer, center_W=W, shift=np.zeros(o), scale=np.ones(o),
                                reward_scale=270.0, gamma=0.99, batch_size=batch, tau=0.005,
                                target_every=2, rng=rng)
                train(5)
                start = time.perf_counter()
                train(args.steps)
                ms = (time.perf_counter() - start) / args.steps * 1e3
                print(f"| {width} | {batch} | {threads} | {ms:.2f} |")


if __name__ == "__main__":
    main()
