"""Small hand-made pieces for method tests: an environment spec, episodes with chosen returns."""

import numpy as np

from bps.envs.make import EnvSpec
from bps.envs.rollout import Episode, Transitions


def spec(obs_dim=2, act_dim=1):
    return EnvSpec(obs_dim, act_dim, -np.ones(act_dim), np.ones(act_dim))


def episode(objective, states=None, act_dim=1):
    """An episode whose objective is `objective` and whose visited states are `states`."""
    if states is None:
        return Episode(objective, objective, 0, None, None)
    states = np.asarray(states, dtype=float)
    T = states.shape[0]
    transitions = Transitions(states, np.zeros((T, act_dim)), np.zeros(T), states,
                              np.zeros(T, dtype=bool))
    return Episode(objective, objective, T, np.ones(T), transitions)
