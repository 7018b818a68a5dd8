"""Noisy worlds: Gaussian noise on the applied action and on the observed state.

The paper's theory covers a stochastic MDP; its tasks are deterministic but for the initial
state. `--env.action-noise σ` adds N(0, σ²) to every action the policy takes, in units of the
action box's half-width, before it is clipped to the box; `--env.observation-noise σ` adds
N(0, σ²) to every observation the policy sees (the raw observation, before any normalizer).
The noise is drawn from the episode's own seed, so an episode is the same on every worker and
on every replay, and a policy's return is a random variable of its seed alone.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

NOISE_STREAM = 0x6E6F
"""Mixed into the episode's seed for the noise generator, so that the noise does not repeat the
numbers the environment draws from the same seed for its initial state."""


class NoisyWorld(gym.Wrapper):
    """Adds seeded Gaussian noise to actions (scaled to the box's half-width) and observations."""

    def __init__(self, env: gym.Env, action_noise: float = 0.0,
                 observation_noise: float = 0.0) -> None:
        super().__init__(env)
        self.action_noise, self.observation_noise = action_noise, observation_noise
        space = env.action_space
        assert isinstance(space, gym.spaces.Box), "inspect_env checks the action space first"
        self.low, self.high = np.asarray(space.low, float), np.asarray(space.high, float)
        self.half_width = (self.high - self.low) / 2
        self.rng = np.random.default_rng()

    def reset(self, *, seed: int | None = None,
              options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        # an unseeded reset (Gymnasium's checkers, a user's loop) draws fresh noise
        self.rng = np.random.default_rng(None if seed is None else [seed, NOISE_STREAM])
        obs, info = self.env.reset(seed=seed, options=options)
        return self._observe(obs), info

    def step(self, action: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        if self.action_noise > 0:
            noise = self.rng.normal(0.0, self.action_noise, self.low.shape)
            action = np.clip(np.asarray(action, float) + noise * self.half_width, self.low,
                             self.high)
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._observe(obs), reward, terminated, truncated, info

    def _observe(self, obs: Any) -> Any:
        if self.observation_noise <= 0:
            return obs
        obs = np.asarray(obs, float)
        return obs + self.rng.normal(0.0, self.observation_noise, obs.shape)
