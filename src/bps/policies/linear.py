"""The deterministic linear policy a = tanh(W ŝ), rescaled to the action box (ALGORITHM §2).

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


def _clip(z: np.ndarray) -> np.ndarray:
    return np.clip(z, -1.0, 1.0)


SQUASH: dict[str, Callable[[np.ndarray], np.ndarray]] = {"tanh": np.tanh, "clip": _clip}
"""What maps W ŝ into (−1, 1) before the rescaling to the action box."""


@dataclass(frozen=True)
class LinearPolicy:
    """θ = vec(W) with W of shape `act x obs`, row-major; no bias.

    `action_low`/`action_high` (shape `act`) define the box that the squashed (−1, 1) is
    mapped onto.
    """

    theta: np.ndarray
    normalizer: Normalizer
    action_low: np.ndarray
    action_high: np.ndarray
    squash: Squash = "tanh"

    @property
    def obs_dim(self) -> int:
        return int(self.normalizer.mean.shape[0])

    @property
    def act_dim(self) -> int:
        return int(self.action_low.shape[0])

    @property
    def W(self) -> np.ndarray:
        return np.asarray(self.theta, dtype=np.float64).reshape(self.act_dim, self.obs_dim)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions for observations of shape `... x obs` (raw, not normalized)."""
        squashed = SQUASH[self.squash](self.normalizer(obs) @ self.W.T)
        half = (self.action_high - self.action_low) / 2.0
        return self.action_low + half * (squashed + 1.0)

    def actor(self) -> Callable[[np.ndarray], np.ndarray]:
        """A fast a = π(s) for one raw observation `o` (constants hoisted out of the step loop)."""
        # squash(W (s − μ)/σ) = squash(W' s + c) with W' = W/σ, c = −W'μ
        W = self.W / self.normalizer.std
        c = -W @ self.normalizer.shift
        half = (self.action_high - self.action_low) / 2.0
        mid = self.action_low + half
        squash = SQUASH[self.squash]
        if np.all(mid == 0.0) and np.all(half == 1.0):
            return lambda obs: squash(W @ obs + c)
        return lambda obs: mid + half * squash(W @ obs + c)

    def save(self, path: str | Path | BinaryIO, **metadata: str) -> None:
        """Write the policy, its normalizer and metadata (such as the env id) to a `.npz` (a
        path, or a file open for writing)."""
        arrays: dict[str, Any] = {f"meta_{k}": np.array(v) for k, v in metadata.items()}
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
                policy = cls(f["theta"], Normalizer(float(f["n"]), f["mean"], f["m2"]),
                             f["action_low"], f["action_high"], squash)  # type: ignore[arg-type]
                meta = {k[5:]: str(f[k]) for k in f.files if k.startswith("meta_")}
        except (*READ_ERRORS, KeyError, TypeError, AttributeError) as e:
            raise unreadable_policy(path, data, e, "a .npz written by LinearPolicy.save (a run "
                                    "folder's final_policy.npz or best_policy.npz)") from e
        return policy, meta
