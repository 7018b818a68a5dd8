"""Pendulum-v1 seen through two features, (sin θ, θ̇), so that a linear policy has 2 parameters
and the acquisition landscape of the paper's Fig. 1 can be drawn on the policy plane."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

ENV_ID = "bps/Pendulum2D-v0"


def make(**kwargs: Any) -> gym.Env:
    env = gym.make("Pendulum-v1", **kwargs).unwrapped
    space = gym.spaces.Box(np.array([-1.0, -8.0]), np.array([1.0, 8.0]), dtype=np.float64)
    return gym.wrappers.TransformObservation(env, lambda o: np.array([o[1], o[2]]), space)


if ENV_ID not in gym.registry:
    gym.register(ENV_ID, entry_point="bps.envs.pendulum2d:make", max_episode_steps=200)
