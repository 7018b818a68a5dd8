"""A replay buffer of every transition collected so far (ALGORITHM §6), grown on demand."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bps.envs.rollout import Transitions


class Batch(NamedTuple):
    """Raw observations and actions in the policy's tanh space (−1, 1); shapes `... x b x ·`."""

    obs: np.ndarray
    actions: np.ndarray
    rewards: np.ndarray
    next_obs: np.ndarray
    terminated: np.ndarray


class ReplayBuffer:
    def __init__(self, obs_dim: int, act_dim: int, capacity: int = 1_000_000) -> None:
        self.capacity, self.size, self.next = capacity, 0, 0
        self._arrays = Batch(np.zeros((0, obs_dim), np.float32), np.zeros((0, act_dim), np.float32),
                             np.zeros(0, np.float32), np.zeros((0, obs_dim), np.float32),
                             np.zeros(0, np.float32))

    def add(self, t: Transitions, action_low: np.ndarray, action_high: np.ndarray) -> None:
        """Store an episode's transitions (actions mapped back to tanh space)."""
        u = 2.0 * (t.actions - action_low) / (action_high - action_low) - 1.0
        rows = Batch(t.observations, u, t.rewards, t.next_observations, t.terminated)
        n = len(t.rewards)
        needed = min(self.capacity, self.size + n)
        if needed > len(self._arrays.rewards):
            new = min(self.capacity, max(needed, 2 * len(self._arrays.rewards), 1024))
            self._arrays = Batch(*[np.concatenate([a, np.zeros((new - len(a),) + a.shape[1:], a.dtype)])
                                   for a in self._arrays])
        index = (self.next + np.arange(n)) % self.capacity
        for store, value in zip(self._arrays, rows, strict=True):
            store[index] = value
        self.next = int((self.next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, rng: np.random.Generator, shape: tuple[int, ...]) -> Batch:
        """Uniform sample with replacement of `shape` transitions (e.g. `k x b`)."""
        index = rng.integers(0, self.size, size=shape)
        return Batch(*[a[index] for a in self._arrays])
