"""Visited states of a policy's rollouts with weights for Σ_t γ^t sums (ALGORITHM §6).

For E rollouts, (1/E) Σ_e Σ_t γ^t f(s_{e,t}) = Σ_j ω_j f(s_j). Keeping every state is exact;
with `max_states` > 0 and more states than that, M states are drawn with probability ∝ γ^t and
given equal weights (Σγ^t)/(E M): an unbiased estimate at a fixed cost.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from bps.envs.rollout import Episode


class StateSample(NamedTuple):
    states: np.ndarray  # M x o, raw
    weights: np.ndarray  # M

    @classmethod
    def from_episodes(cls, episodes: list[Episode], max_states: int,
                      rng: np.random.Generator) -> StateSample:
        states = np.concatenate([e.transitions.observations for e in episodes
                                 if e.transitions is not None])
        weights = np.concatenate([e.weights for e in episodes if e.weights is not None])
        weights = weights / len(episodes)
        if max_states <= 0 or len(weights) <= max_states:
            return cls(states, weights)
        index = rng.choice(len(weights), size=max_states, replace=True, p=weights / weights.sum())
        return cls(states[index], np.full(max_states, weights.sum() / max_states))
