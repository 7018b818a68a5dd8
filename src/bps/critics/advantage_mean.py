"""The advantage mean function of ABS (ALGORITHM §6), a GP mean module like any other.

    m_θ(x) = Ĵ(θ) + b + Σ_k w_k A_k(x),   A_k(x) = Σ_j ω_j [Q̄_k(s_j, π_x(s_j)) − Q̄_k(s_j, π_θ(s_j))]

over the center's own visited states s_j with weights ω_j (γ^t / E, or an unbiased sample of
them), so m_θ(θ) = Ĵ(θ) + b (b = 0 in the paper; mean_offset=fitted fits it) and
∇m_θ(θ) is the deterministic policy gradient of the critics.
The per-critic advantages A_k(x) are the costly part; `CenterAdvantages` computes them once per
policy for as long as the critics, the center and the normalizer stay as they are, so the new
weights after each datum cost nothing. Critics run in float32; values and gradients cross into
the float64 GP here.
"""

from __future__ import annotations

from typing import Any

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


class CenterAdvantages:
    """A_k(x) for the center θ (`d`) and its state sample, per critic (`K`), remembered per
    policy x. Valid while the critics, θ and the normalizer in `policy` are unchanged: whoever
    trains the critics makes a new one. Evaluates policies in chunks of `chunk`."""

    def __init__(self, ensemble: CriticEnsemble, center: np.ndarray, sample: StateSample,
                 policy: PolicyForm, chunk: int = 16) -> None:
        self.ensemble, self.policy, self.chunk = ensemble, policy, chunk
        dtype = ensemble.dtype
        self.center = torch.as_tensor(center, dtype=dtype)
        self.obs = policy.normalize(sample.states)
        self.omega = torch.as_tensor(sample.weights, dtype=dtype)
        with torch.no_grad():
            self.q_center = ensemble.q_mean(self.obs,
                                            policy.actions_each(self.center[None], self.obs)[0])
        self.known: dict[bytes, Tensor] = {}  # x's bytes (float64) → A(x), `K`

    def __call__(self, X: np.ndarray) -> Tensor:
        """`K x q` for the policies `X` (`q x d`), in the critics' dtype."""
        X = np.asarray(X, dtype=np.float64)
        keys = [x.tobytes() for x in X]
        new = [k for k in dict.fromkeys(keys) if k not in self.known]
        with torch.no_grad():
            for i in range(0, len(new), self.chunk):
                part = new[i : i + self.chunk]
                thetas = torch.as_tensor(np.stack([np.frombuffer(k) for k in part]),
                                         dtype=self.ensemble.dtype)
                adv = advantages(self.ensemble, self.policy, thetas, self.q_center, self.obs,
                                 self.omega)
                self.known.update(zip(part, adv.T, strict=True))
        if not keys:
            return torch.zeros(self.ensemble.critics, 0, dtype=self.ensemble.dtype)
        return torch.stack([self.known[k] for k in keys], 1)

    def peek(self, X: np.ndarray) -> Tensor:
        """`K x q` for the policies `X` (`q x d`), computed without remembering them (a
        prediction must leave the numbers of later calls as they would have been)."""
        thetas = torch.as_tensor(np.asarray(X, dtype=np.float64), dtype=self.ensemble.dtype)
        with torch.no_grad():
            return advantages(self.ensemble, self.policy, thetas, self.q_center, self.obs,
                              self.omega)

    def gradient(self, x: np.ndarray, w: Tensor) -> np.ndarray:
        """∇_x Σ_k w_k A_k(x)."""
        theta = torch.as_tensor(x, dtype=self.ensemble.dtype).requires_grad_(True)
        adv = advantages(self.ensemble, self.policy, theta[None], self.q_center, self.obs,
                         self.omega)
        (grad,) = torch.autograd.grad(w @ adv[:, 0], theta)
        return grad.double().numpy()


class AdvantageMean:
    """m_θ for the center θ (`d`) with measured return Ĵ(θ), its state sample, critic
    weights `w` (`K`) and offset b; `policy` is the policies' form (squash, normalizer). Pass
    the `advantages` of the same critics and center to share what they have computed."""

    learns_constant = False
    offset = 0.0  # checkpoints from before mean_offset have none

    def __init__(self, ensemble: CriticEnsemble, weights: np.ndarray, center: np.ndarray,
                 center_return: float, sample: StateSample, policy: PolicyForm,
                 chunk: int = 16, advantages: CenterAdvantages | None = None,
                 offset: float = 0.0) -> None:
        self.center_return, self.offset = center_return, offset
        self.w = torch.as_tensor(weights, dtype=ensemble.dtype)
        self.advantages = advantages or CenterAdvantages(ensemble, center, sample, policy, chunk)

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Checkpoints from before CenterAdvantages hold its fields on the mean itself (the
        oldest lack `policy`: their mean is only read, never evaluated)."""
        if "advantages" not in state:
            shared = CenterAdvantages.__new__(CenterAdvantages)
            shared.__dict__.update({k: state.pop(k, None) for k in ("ensemble", "policy",
                                                                     "chunk", "center", "obs",
                                                                     "omega", "q_center")})
            shared.known = {}
            state["advantages"] = shared
        self.__dict__.update(state)

    def __call__(self, X: np.ndarray) -> np.ndarray:
        if not len(X):
            return np.zeros(0)
        return self.center_return + self.offset + (self.w @ self.advantages(X)).double().numpy()

    def predict(self, X: np.ndarray) -> np.ndarray:
        """m_θ at `X` (`q x d`), as `__call__`, leaving what the advantages remember unchanged."""
        return self.center_return + self.offset + (self.w @ self.advantages.peek(X)).double().numpy()

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self.advantages.gradient(x, self.w)
