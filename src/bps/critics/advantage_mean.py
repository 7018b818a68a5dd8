"""The advantage mean function of ABS (ALGORITHM §6), a GP mean module like any other.

    m_θ(x) = Ĵ(θ) + Σ_k w_k Σ_j ω_j [Q̄_k(s_j, π_x(s_j)) − Q̄_k(s_j, π_θ(s_j))]

over the center's own visited states s_j with weights ω_j (γ^t / E, or an unbiased sample of
them), so m_θ(θ) = Ĵ(θ) and ∇m_θ(θ) is the deterministic policy gradient of the critics.
Critics run in float32; values and gradients cross into the float64 GP here.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor

from bps.critics.ensemble import CriticEnsemble
from bps.critics.state_sample import StateSample
from bps.policies.torch_form import PolicyForm


def advantages(ensemble: CriticEnsemble, policy: PolicyForm, thetas: Tensor, q_center: Tensor,
               obs: Tensor, weights: Tensor) -> Tensor:
    """Σ_j ω_j [Q̄_k(s_j, π_x(s_j)) − Q̄_k(s_j, π_θ(s_j))] per critic and policy: `K x q`,
    given `q_center` = Q̄_k(s_j, π_θ(s_j)) (`K x b`)."""
    q_x = ensemble.q_mean(obs, policy.actions_each(thetas, obs))  # K x q x b
    return ((q_x - q_center.unsqueeze(1)) * weights).sum(-1)


class AdvantageMean:
    """m_θ for the center θ (`d`) with measured return Ĵ(θ), its state sample, and critic
    weights `w` (`K`); `policy` is the policies' form (squash, normalizer). Evaluates policies
    in chunks of `chunk` to bound memory."""

    learns_constant = False

    def __init__(self, ensemble: CriticEnsemble, weights: np.ndarray, center: np.ndarray,
                 center_return: float, sample: StateSample, policy: PolicyForm,
                 chunk: int = 16) -> None:
        self.ensemble, self.policy = ensemble, policy
        self.center_return, self.chunk = center_return, chunk
        dtype = ensemble.dtype
        self.w = torch.as_tensor(weights, dtype=dtype)
        self.center = torch.as_tensor(center, dtype=dtype)
        self.obs = policy.normalize(sample.states)
        self.omega = torch.as_tensor(sample.weights, dtype=dtype)
        with torch.no_grad():
            self.q_center = ensemble.q_mean(self.obs,
                                            policy.actions_each(self.center[None], self.obs)[0])

    def __call__(self, X: np.ndarray) -> np.ndarray:
        out = []
        with torch.no_grad():
            for i in range(0, len(X), self.chunk):
                thetas = torch.as_tensor(X[i : i + self.chunk], dtype=self.ensemble.dtype)
                adv = advantages(self.ensemble, self.policy, thetas, self.q_center, self.obs,
                                 self.omega)
                out.append((self.w @ adv).double().numpy())
        return self.center_return + np.concatenate(out) if out else np.zeros(0)

    def gradient(self, x: np.ndarray) -> np.ndarray:
        theta = torch.as_tensor(x, dtype=self.ensemble.dtype).requires_grad_(True)
        adv = advantages(self.ensemble, self.policy, theta[None], self.q_center, self.obs,
                         self.omega)
        (grad,) = torch.autograd.grad(self.w @ adv[:, 0], theta)
        return grad.double().numpy()
