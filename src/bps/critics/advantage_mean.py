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

import numpy as np
import torch
from torch import Tensor

from bps.critics.ensemble import CriticEnsemble
from bps.critics.state_sample import StateSample
from bps.errors import CheckpointError
from bps.policies.torch_form import PolicyForm
from bps.state import State, array, check_keys, instance, normalizer, tensor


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

    def state_dict(self) -> State:
        """Everything but the critics (the owner's): the center's states and values, and the
        advantages computed so far (`known_thetas`, `n x d`, and `known`, `n x K`)."""
        d, K = self.center.shape[0], self.ensemble.critics
        thetas = [np.frombuffer(k) for k in self.known]
        return {"policy": self.policy, "chunk": self.chunk, "center": self.center,
                "obs": self.obs, "omega": self.omega, "q_center": self.q_center,
                "known_thetas": np.stack(thetas) if thetas else np.zeros((0, d)),
                "known": (torch.stack(list(self.known.values())) if self.known
                          else torch.zeros(0, K, dtype=self.ensemble.dtype))}

    @classmethod
    def from_state_dict(cls, state: State, ensemble: CriticEnsemble, dim: int) -> CenterAdvantages:
        """The advantages `state_dict` gave, of `ensemble`'s critics, for policies of `dim`
        parameters."""
        s = check_keys(state, ("policy", "chunk", "center", "obs", "omega", "q_center",
                               "known_thetas", "known"), "center advantages")
        dtype, K = ensemble.dtype, ensemble.critics
        form = instance(s["policy"], PolicyForm, "center advantages policy")
        normalizer(form.normalizer, form.obs_dim, "center advantages policy normalizer")
        instance(form.hidden, int, "center advantages policy hidden")
        if form.shape.dim != dim:
            raise CheckpointError(f"center advantages policy has {form.shape.dim} parameters "
                                  f"({form.hidden} hidden units), expected {dim}")
        b = tensor(s["obs"], (None, form.obs_dim), "center advantages obs", dtype).shape[0]
        tensor(s["center"], (dim,), "center advantages center", dtype)
        tensor(s["omega"], (b,), "center advantages omega", dtype)
        tensor(s["q_center"], (K, b), "center advantages q_center", dtype)
        n = array(s["known_thetas"], (None, dim), "center advantages known_thetas").shape[0]
        tensor(s["known"], (n, K), "center advantages known", dtype)
        out = cls.__new__(cls)
        out.ensemble, out.policy = ensemble, form
        out.chunk = instance(s["chunk"], int, "center advantages chunk")
        out.center, out.obs, out.omega, out.q_center = s["center"], s["obs"], s["omega"], \
            s["q_center"]
        out.known = {x.tobytes(): a for x, a in zip(s["known_thetas"], s["known"], strict=True)}
        return out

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

    def __init__(self, ensemble: CriticEnsemble, weights: np.ndarray, center: np.ndarray,
                 center_return: float, sample: StateSample, policy: PolicyForm,
                 chunk: int = 16, advantages: CenterAdvantages | None = None,
                 offset: float = 0.0) -> None:
        self.center_return, self.offset = center_return, offset
        self.w = torch.as_tensor(weights, dtype=ensemble.dtype)
        self.advantages = advantages or CenterAdvantages(ensemble, center, sample, policy, chunk)

    def state_dict(self) -> State:
        """The weights, Ĵ(θ) and b; not the advantages it reads, which the owner keeps."""
        return {"w": self.w, "center_return": self.center_return, "offset": self.offset}

    @classmethod
    def from_state_dict(cls, state: State, advantages: CenterAdvantages) -> AdvantageMean:
        s = check_keys(state, ("w", "center_return", "offset"), "an advantage mean")
        ensemble = advantages.ensemble
        out = cls.__new__(cls)
        out.w = tensor(s["w"], (ensemble.critics,), "advantage mean w", ensemble.dtype)
        out.center_return = instance(s["center_return"], float, "advantage mean center_return")
        out.offset = instance(s["offset"], float, "advantage mean offset")
        out.advantages = advantages
        return out

    def __call__(self, X: np.ndarray) -> np.ndarray:
        if not len(X):
            return np.zeros(0)
        return self.center_return + self.offset + (self.w @ self.advantages(X)).double().numpy()

    def predict(self, X: np.ndarray) -> np.ndarray:
        """m_θ at `X` (`q x d`), as `__call__`, leaving what the advantages remember unchanged."""
        return self.center_return + self.offset + (self.w @ self.advantages.peek(X)).double().numpy()

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return self.advantages.gradient(x, self.w)
