"""Episode seeds derived from (run seed, stream, iteration, policy, episode).

Each episode gets its own seed, so the numbers do not depend on which worker plays it.
"""

from __future__ import annotations

import numpy as np

LEARN, EVALUATE, DEPLOY, LEARN_ONLINE = 0, 1, 2, 3
"""Seed streams: learning episodes, re-evaluations of candidates, `bps evaluate`, and the
learning episodes of a method that plays them itself (deep RL), by their number in the run."""


def episode_seed(run_seed: int, stream: int, iteration: int, policy: int, episode: int) -> int:
    sequence = np.random.SeedSequence(entropy=run_seed, spawn_key=(stream, iteration, policy, episode))
    return int(sequence.generate_state(1, dtype=np.uint32)[0])
