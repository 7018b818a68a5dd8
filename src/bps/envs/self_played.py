"""The environment of a method that plays its learning episodes itself (deep RL), with BPS's seeds
and scores.

The learner resets and steps the environment as it likes (Stable-Baselines3 resets it again as
soon as an episode ends). `SelfPlayedEpisodes` gives the k-th reset the seed of learning
episode k, whatever seed the learner passes, so the episodes do not depend on the learner's
seeding and a resumed run rebuilds the environment exactly: reset with the seed of the next
episode. Each finished episode is scored as `play_episode` scores one (objective and return)
and kept until `take_finished`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np

from bps.config import EnvConfig
from bps.envs.contract import check_observation, non_finite_reward, step_values
from bps.envs.rollout import Episode


class SelfPlayedEpisodes(gym.Wrapper):
    """`env` whose k-th reset (k = 0, 1, …) uses `seed_of(k)`; `next_episode` is that k."""

    def __init__(self, env: gym.Env, seed_of: Callable[[int], int], config: EnvConfig) -> None:
        super().__init__(env)
        self.seed_of, self.config = seed_of, config
        self.next_episode = 0
        self.simulation = 0.0
        """Seconds spent in the environment's step and reset, so far."""
        self._finished: list[Episode] = []
        self._seed = 0
        self._last_obs: np.ndarray = np.zeros(0)
        """The observation the learner acts on (for the message of a non-finite reward)."""
        self._objective, self._ret, self._discount, self._t = 0.0, 0.0, 1.0, 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[Any, dict[str, Any]]:
        """Start learning episode `next_episode` (the learner's `seed` is ignored)."""
        self._seed = self.seed_of(self.next_episode)
        self.next_episode += 1
        self._objective, self._ret, self._discount, self._t = 0.0, 0.0, 1.0, 0
        start = time.perf_counter()
        obs, info = self.env.reset(seed=self._seed, options=options)
        self.simulation += time.perf_counter() - start
        check_observation(self.env, obs, self.observation_space.shape, "reset", 0, self._seed)
        self._last_obs = obs
        return obs, info

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        start = time.perf_counter()
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.simulation += time.perf_counter() - start
        check_observation(self.env, obs, self.observation_space.shape, "step", self._t,
                          self._seed)
        reward, done = step_values(self.env, reward, terminated, truncated, self._t, self._seed)
        if not math.isfinite(reward):
            raise non_finite_reward(self.env, reward, self._last_obs, action, self._t, self._seed)
        c = self.config
        self._objective += self._discount * (reward - c.survival_bonus) / c.reward_scale
        self._ret += reward
        self._discount *= c.gamma
        self._t += 1
        self._last_obs = obs
        if done:
            self._finished.append(Episode(self._objective, self._ret, self._t, None, None))
        return obs, reward, terminated, truncated, info

    def take_finished(self) -> list[Episode]:
        """The episodes finished since the last call, in order."""
        done, self._finished = self._finished, []
        return done
