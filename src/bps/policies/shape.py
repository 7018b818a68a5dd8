"""θ's layout: the searched policy's parameters as one vector, its layers read from it, and θ₀.

With `hidden` = 0 the policy is linear, u = squash(W ŝ), and θ = vec(W) (W: `a x o`, row-major),
d = a·o. With `hidden` = H > 0 it has one tanh hidden layer, u = squash(W₂ tanh(W₁ ŝ + b₁)), and
θ = [vec(W₁) (`H x o`), b₁ (`H`), vec(W₂) (`a x H`)], d = H·o + H + a·H. The layers are views of
θ's last axis, for NumPy arrays and torch tensors alike, so the NumPy actor and the critics'
torch form read the same numbers from the same places.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Generic, NamedTuple, TypeVar

import numpy as np

if TYPE_CHECKING:
    from torch import Tensor

    A = TypeVar("A", np.ndarray, Tensor)
else:
    A = TypeVar("A")

HIDDEN_INIT_STREAM = 13
"""The spawn key of the hidden layer's initial weights, beside the method's generator (99),
ABS's critics (7), pycma's sampler (11) and the deep-RL learners (98)."""


class Layers(NamedTuple, Generic[A]):
    """The hidden-layer policy's parameters for θ of shape `... x d`."""

    W1: A
    """`... x H x o`"""
    b1: A
    """`... x H`"""
    W2: A
    """`... x a x H`"""


class PolicyShape(NamedTuple):
    """A policy from `obs` observations to `act` actions, through `hidden` tanh units (0: none,
    the linear policy)."""

    obs: int
    act: int
    hidden: int = 0

    @property
    def dim(self) -> int:
        """d, the number of parameters in θ."""
        o, a, h = self.obs, self.act, self.hidden
        return a * o if h == 0 else h * o + h + a * h

    def linear(self, theta: A) -> A:
        """W (`... x a x o`) of the linear policy's θ (`... x d`)."""
        assert self.hidden == 0, "a policy with a hidden layer has no single W"
        return theta.reshape(*theta.shape[:-1], self.act, self.obs)

    def layers(self, theta: A) -> Layers[A]:
        """W₁, b₁ and W₂ of the hidden-layer policy's θ (`... x d`)."""
        o, a, h = self.obs, self.act, self.hidden
        assert h > 0, "the linear policy has no hidden layer"
        lead = theta.shape[:-1]
        return Layers(theta[..., : h * o].reshape(*lead, h, o), theta[..., h * o : h * o + h],
                      theta[..., h * o + h :].reshape(*lead, a, h))

    def initial(self, seed: int) -> np.ndarray:
        """θ₀ for the run seed `seed`: 0 for the linear policy. With a hidden layer, θ = 0 is a
        saddle (no gradient reaches W₁ while W₂ = 0, nor W₂ while W₁ = 0), so W₁ is drawn from
        LeCun's normal N(0, 1/o), which keeps W₁ ŝ of unit scale for normalized states, and
        b₁ = 0, W₂ = 0: the first action is 0, as the linear policy's. Drawn from a stream of its
        own, so that the methods' streams are those of the linear policy."""
        theta = np.zeros(self.dim)
        if self.hidden > 0:
            rng = np.random.default_rng(
                np.random.SeedSequence(entropy=seed, spawn_key=(HIDDEN_INIT_STREAM,)))
            W1 = rng.normal(0.0, 1.0 / np.sqrt(self.obs), (self.hidden, self.obs))
            theta[: W1.size] = W1.ravel()
        return theta
