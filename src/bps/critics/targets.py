"""What a TD step regresses onto: the policy whose Q is estimated, and the targets' parts.

Every regression target has the form y = base + discount · twin(Q_targ(s_boot, π_θ(s_boot))):

- one-step TD on a replay row (ALGORITHM §6): base r/scale, discount γ(1 − terminated),
  s_boot = s′;
- a Monte-Carlo return on the current center's own rollout (`CenterReturns`): base
  Σ_{t′≥t} γ^(t′−t) r_t′/scale to the episode's end, discount γ^(T−t) if the episode was
  truncated (0 if it terminated), s_boot its last next-state. The center is deterministic and
  its actions are π_θ's, so this is an unbiased sample of Q^{π_θ}(s_t, a_t).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from bps.envs.rollout import Episode
from bps.policies.torch_form import PolicyForm


class TDProblem(NamedTuple):
    """Whose Q the critics estimate: the center θ (`d`) under `policy`, in the MDP (γ, scale)."""

    theta: np.ndarray
    policy: PolicyForm
    gamma: float
    reward_scale: float


class TDBatch(NamedTuple):
    """A minibatch per critic (`K x b x ·`), observations normalized: y = base + discount · V(s_boot)."""

    obs: Tensor
    actions: Tensor
    base: Tensor
    discount: Tensor
    next_obs: Tensor


def discounted_to_go(rewards: np.ndarray, gamma: float) -> np.ndarray:
    """G_t = Σ_{t′≥t} γ^(t′−t) r_t′ for one episode's `rewards` (`T`)."""
    out = np.zeros(len(rewards))
    g = 0.0
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] + gamma * g
        out[t] = g
    return out


class CenterReturns(NamedTuple):
    """The center's own transitions (`n` rows, observations raw until `normalized`) with their
    Monte-Carlo target parts."""

    obs: Tensor
    actions: Tensor
    base: Tensor
    discount: Tensor
    boot_obs: Tensor

    @classmethod
    def from_episodes(cls, episodes: list[Episode], action_low: np.ndarray,
                      action_high: np.ndarray, gamma: float, reward_scale: float,
                      policy: PolicyForm) -> CenterReturns:
        parts: list[list[np.ndarray]] = [[], [], [], [], []]
        for e in episodes:
            t = e.transitions
            assert t is not None
            T = len(t.rewards)
            steps_left = T - np.arange(T)
            truncated = not bool(t.terminated[-1])
            parts[0].append(t.observations)
            parts[1].append(2.0 * (t.actions - action_low) / (action_high - action_low) - 1.0)
            parts[2].append(discounted_to_go(np.asarray(t.rewards, np.float64), gamma) / reward_scale)
            parts[3].append(gamma ** steps_left * float(truncated))
            parts[4].append(np.repeat(t.next_observations[-1:], T, 0))
        obs, actions, base, discount, boot = (np.concatenate(p) for p in parts)
        d = policy.dtype
        return cls(policy.normalize(obs), torch.as_tensor(actions, dtype=d),
                   torch.as_tensor(base, dtype=d), torch.as_tensor(discount, dtype=d),
                   policy.normalize(boot))

    def sample(self, generator: torch.Generator, shape: tuple[int, int]) -> TDBatch:
        """Rows drawn uniformly with replacement, `K x m`."""
        index = torch.randint(0, len(self.base), shape, generator=generator)
        return TDBatch(self.obs[index], self.actions[index], self.base[index],
                       self.discount[index], self.boot_obs[index])
