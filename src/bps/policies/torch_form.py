"""The policy's squashed action u = squash(W ŝ) in torch, for the critics (ALGORITHM §2, §6); with
a hidden layer, u = squash(W₂ tanh(W₁ ŝ + b₁)).

The critics see actions in the squashed space (−1, 1) (the replay maps the environment's
actions back there) and differentiate Q(s, u(θ, s)) through the policy, so they need the same
policy as `LinearPolicy`, written with torch operations. This is the one place where they get it.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from bps.config import Squash
from bps.policies.normalizer import Normalizer
from bps.policies.shape import PolicyShape


def _clip(z: Tensor) -> Tensor:
    return z.clamp(-1.0, 1.0)


TORCH_SQUASH: dict[str, Callable[[Tensor], Tensor]] = {"tanh": torch.tanh, "clip": _clip}
"""The torch twin of `linear.SQUASH` (the clip has zero gradient where it clips)."""


class PolicyForm(NamedTuple):
    """u = squash(W ŝ) with θ = vec(W), W of shape `a x o` (row-major), ŝ normalized by
    `normalizer`; with `hidden` H > 0, u = squash(W₂ tanh(W₁ ŝ + b₁)) with θ's layout of
    `bps.policies.shape`. Every method takes normalized states `obs`."""

    act_dim: int
    obs_dim: int
    normalizer: Normalizer
    squash: Squash = "tanh"
    dtype: torch.dtype = torch.float32
    hidden: int = 0

    @property
    def shape(self) -> PolicyShape:
        return PolicyShape(self.obs_dim, self.act_dim, self.hidden)

    def normalize(self, states: np.ndarray) -> Tensor:
        """ŝ for raw `states` (`... x o`): normalized in float64, then cast to the critics' dtype."""
        return torch.as_tensor(self.normalizer(states), dtype=self.dtype)

    def weights(self, thetas: Tensor) -> Tensor:
        """W for θ of shape `... x d` (the linear policy): `... x a x o`."""
        return self.shape.linear(thetas)

    def actions(self, theta: Tensor, obs: Tensor) -> Tensor:
        """One policy θ (`d`) on states `obs` (`... x o`): `... x a`."""
        if self.hidden == 0:
            z = obs @ self.weights(theta).T
        else:
            W1, b1, W2 = self.shape.layers(theta)
            z = torch.tanh(obs @ W1.T + b1) @ W2.T
        return TORCH_SQUASH[self.squash](z)

    def actions_each(self, thetas: Tensor, obs: Tensor) -> Tensor:
        """Each of `q` policies (`q x d`) on the shared states `obs` (`b x o`): `q x b x a`."""
        if self.hidden == 0:
            z = torch.einsum("bo,qao->qba", obs, self.weights(thetas))
        else:
            W1, b1, W2 = self.shape.layers(thetas)
            h = torch.tanh(torch.einsum("bo,qho->qbh", obs, W1) + b1[:, None, :])
            z = torch.einsum("qbh,qah->qba", h, W2)
        return TORCH_SQUASH[self.squash](z)

    def actions_own(self, thetas: Tensor, obs: Tensor) -> Tensor:
        """State j under its own policy θ_j (`thetas`: `b x d`, `obs`: `b x o`): `b x a`."""
        if self.hidden == 0:
            z = torch.einsum("bo,bao->ba", obs, self.weights(thetas))
        else:
            W1, b1, W2 = self.shape.layers(thetas)
            h = torch.tanh(torch.einsum("bo,bho->bh", obs, W1) + b1)
            z = torch.einsum("bh,bah->ba", h, W2)
        return TORCH_SQUASH[self.squash](z)
