"""The deterministic policy that BPS searches: a = tanh(W ŝ), rescaled to the action box
(ALGORITHM §2), or with a hidden layer of H tanh units, a = tanh(W₂ tanh(W₁ ŝ + b₁)) rescaled
(`--policy.hidden H`; θ's layout: `bps.policies.shape`).

`squash="clip"` gives the original ARS paper's policy instead: W ŝ clipped to the box, as the
simulator clips a raw linear action.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from bps.archives import READ_ERRORS, unreadable_policy
from bps.config import Squash
from bps.policies.normalizer import Normalizer
from bps.policies.shape import PolicyShape


def _clip(z: np.ndarray) -> np.ndarray:
    return np.clip(z, -1.0, 1.0)


SQUASH: dict[str, Callable[[np.ndarray], np.ndarray]] = {"tanh": np.tanh, "clip": _clip}
"""What maps W ŝ (or W₂ h) into (−1, 1) before the rescaling to the action box."""


@dataclass(frozen=True)
class LinearPolicy:
    """θ = vec(W) with W of shape `act x obs`, row-major, no bias; with `hidden` H > 0,
    θ = [vec(W₁), b₁, vec(W₂)] (`bps.policies.shape`).

    `action_low`/`action_high` (shape `act`) define the box that the squashed (−1, 1) is
    mapped onto.
    """

    theta: np.ndarray
    normalizer: Normalizer
    action_low: np.ndarray
    action_high: np.ndarray
    squash: Squash = "tanh"
    hidden: int = 0

    @property
    def obs_dim(self) -> int:
        return int(self.normalizer.mean.shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.action_low.shape[0])

    @property
    def shape(self) -> PolicyShape:
        return PolicyShape(self.obs_dim, self.act_dim, self.hidden)

    @property
    def W(self) -> np.ndarray:
        """The linear policy's map, `act x obs`."""
        return self.shape.linear(np.asarray(self.theta, dtype=np.float64))

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions for observations of shape `... x obs` (raw, not normalized)."""
        s = self.normalizer(obs)
        if self.hidden == 0:
            z = s @ self.W.T
        else:
            W1, b1, W2 = self.shape.layers(np.asarray(self.theta, dtype=np.float64))
            z = np.tanh(s @ W1.T + b1) @ W2.T
        squashed = SQUASH[self.squash](z)
        half = (self.action_high - self.action_low) / 2.0
        return self.action_low + half * (squashed + 1.0)

    def actor(self) -> Callable[[np.ndarray], np.ndarray]:
        """A fast a = π(s) for one raw observation `o` (constants hoisted out of the step loop)."""
        half = (self.action_high - self.action_low) / 2.0
        mid = self.action_low + half
        squash = SQUASH[self.squash]
        unit_box = bool(np.all(mid == 0.0) and np.all(half == 1.0))
        if self.hidden > 0:
            # W₁ (s − μ)/σ + b₁ = W₁' s + c₁ with W₁' = W₁/σ, c₁ = b₁ − W₁'μ
            W1, b1, W2 = self.shape.layers(np.asarray(self.theta, dtype=np.float64))
            W1 = W1 / self.normalizer.std
            c1 = b1 - W1 @ self.normalizer.shift
            if unit_box:
                return lambda obs: squash(W2 @ np.tanh(W1 @ obs + c1))
            return lambda obs: mid + half * squash(W2 @ np.tanh(W1 @ obs + c1))
        # squash(W (s − μ)/σ) = squash(W' s + c) with W' = W/σ, c = −W'μ
        W = self.W / self.normalizer.std
        c = -W @ self.normalizer.shift
        if unit_box:
            return lambda obs: squash(W @ obs + c)
        return lambda obs: mid + half * squash(W @ obs + c)

    def save(self, path: str | Path | BinaryIO, **metadata: str) -> None:
        """Write the policy, its normalizer and metadata (such as the env id) to a `.npz` (a
        path, or a file open for writing)."""
        arrays: dict[str, Any] = {f"meta_{k}": np.array(v) for k, v in metadata.items()}
        if self.hidden > 0:  # a linear policy's file is as it was before the hidden layer
            arrays["hidden"] = np.array(self.hidden)
        np.savez(path, theta=self.theta, n=self.normalizer.n, mean=self.normalizer.mean,
                 m2=self.normalizer.m2, action_low=self.action_low, action_high=self.action_high,
                 squash=np.array(self.squash), **arrays)

    @classmethod
    def load(cls, path: str | Path, data: bytes | None = None
             ) -> tuple[LinearPolicy, dict[str, str]]:
        """Read a policy written by `save` (from `data`, the file's bytes, where the caller has
        read them); returns it with its metadata. Pickles are refused."""
        try:
            with np.load(path if data is None else io.BytesIO(data), allow_pickle=False) as f:
                squash = str(f["squash"]) if "squash" in f.files else "tanh"  # older files
                if squash not in SQUASH:
                    raise ValueError(f"unknown squash {squash!r}")
                hidden = int(f["hidden"]) if "hidden" in f.files else 0  # linear: none
                policy = cls(f["theta"], Normalizer(float(f["n"]), f["mean"], f["m2"]),
                             f["action_low"], f["action_high"], squash,  # type: ignore[arg-type]
                             hidden)
                if hidden < 0 or policy.theta.shape != (policy.shape.dim,):
                    raise ValueError(
                        f"θ has shape {policy.theta.shape}, but a policy from {policy.obs_dim} "
                        f"observations to {policy.act_dim} actions with {hidden} hidden units "
                        f"has {policy.shape.dim} parameters")
                meta = {k[5:]: str(f[k]) for k in f.files if k.startswith("meta_")}
        except (*READ_ERRORS, KeyError, TypeError, AttributeError) as e:
            raise unreadable_policy(path, data, e, "a .npz written by LinearPolicy.save (a run "
                                    "folder's final_policy.npz or best_policy.npz)") from e
        return policy, meta
