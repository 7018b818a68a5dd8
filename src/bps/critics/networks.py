"""An ensemble of e MLP critics evaluated as one batched computation (no loop over members).

Each member: [s, a] → [Dense h → Dropout → LayerNorm → ReLU] × 2 → Dense 1 → tanh
(ALGORITHM §6). Parameters are stacked along a leading member axis `e`, so one Adam over
them is exactly e independent Adams (Adam is elementwise).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn


def _linear_init(e: int, fan_in: int, fan_out: int, generator: torch.Generator,
                 dtype: torch.dtype) -> tuple[Tensor, Tensor]:
    """PyTorch's nn.Linear default: U(−1/√fan_in, 1/√fan_in) for weights and biases."""
    bound = 1.0 / math.sqrt(fan_in)
    W = (torch.rand(e, fan_in, fan_out, generator=generator, dtype=dtype) * 2 - 1) * bound
    b = (torch.rand(e, 1, fan_out, generator=generator, dtype=dtype) * 2 - 1) * bound
    return W, b


class EnsembleMLP(nn.Module):
    """`members` critics with inputs of size `in_dim`; forward maps `e x b x in` → `e x b`."""

    def __init__(self, members: int, in_dim: int, hidden: int, dropout: float,
                 generator: torch.Generator, dtype: torch.dtype = torch.float32) -> None:
        super().__init__()
        self.members, self.in_dim, self.hidden, self.dropout = members, in_dim, hidden, dropout
        W1, b1 = _linear_init(members, in_dim, hidden, generator, dtype)
        W2, b2 = _linear_init(members, hidden, hidden, generator, dtype)
        W3, b3 = _linear_init(members, hidden, 1, generator, dtype)
        self.W1, self.b1 = nn.Parameter(W1), nn.Parameter(b1)
        self.W2, self.b2 = nn.Parameter(W2), nn.Parameter(b2)
        self.W3, self.b3 = nn.Parameter(W3), nn.Parameter(b3)
        ones = torch.ones(members, 1, hidden, dtype=dtype)
        zeros = torch.zeros(members, 1, hidden, dtype=dtype)
        self.g1, self.beta1 = nn.Parameter(ones.clone()), nn.Parameter(zeros.clone())
        self.g2, self.beta2 = nn.Parameter(ones.clone()), nn.Parameter(zeros.clone())

    def reinitialize(self, member: int, generator: torch.Generator) -> None:
        """Fresh weights for one member (in place; the others are untouched)."""
        fresh = EnsembleMLP(1, self.in_dim, self.hidden, self.dropout, generator, self.W1.dtype)
        with torch.no_grad():
            for name, p in self.named_parameters():
                p[member].copy_(getattr(fresh, name)[0])

    def _block(self, x: Tensor, W: Tensor, b: Tensor, g: Tensor, beta: Tensor,
               generator: torch.Generator | None) -> Tensor:
        h = torch.baddbmm(b, x, W)
        if generator is not None and self.training and self.dropout > 0:
            keep = torch.empty_like(h).bernoulli_(1.0 - self.dropout, generator=generator)
            h = h * keep / (1.0 - self.dropout)
        h = nn.functional.layer_norm(h, (h.shape[-1],), eps=1e-5)
        return torch.relu(torch.addcmul(beta, h, g))

    def features(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """The last hidden layer, `e x b x h` (the features the output layer reads)."""
        h = self._block(x, self.W1, self.b1, self.g1, self.beta1, generator)
        return self._block(h, self.W2, self.b2, self.g2, self.beta2, generator)

    def forward(self, x: Tensor, generator: torch.Generator | None = None) -> Tensor:
        """Dropout is applied in training mode when a `generator` (for its masks) is given."""
        h = self.features(x, generator)
        return torch.tanh(torch.baddbmm(self.b3, h, self.W3)).squeeze(-1)
