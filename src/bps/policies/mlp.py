"""A deterministic MLP actor a = tanh(f(s)), rescaled to the action box: the policy of the deep-RL
references (SAC's mean action, TD3's actor), evaluated with NumPy.

f is a stack of affine layers with ReLU between them, as Stable-Baselines3 builds both actors
(SAC: `latent_pi` then `mu`; TD3: `mu`). The forward pass runs in float32, the networks' dtype,
so the episodes of `bps evaluate` need neither torch nor Stable-Baselines3.
"""

from __future__ import annotations

import io
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np

from bps.archives import READ_ERRORS, unreadable_policy

KIND = "mlp"
"""The `kind` a policy file of this class holds (linear policy files have none)."""


@dataclass(frozen=True)
class MLPPolicy:
    """`weights[i]` has shape `out_i x in_i` and `biases[i]` `out_i` (float32); the first layer
    reads the raw observation (`obs`), the last gives the `act` pre-tanh actions.
    `action_low`/`action_high` (shape `act`) define the box that tanh's (−1, 1) is mapped onto.
    """

    weights: tuple[np.ndarray, ...]
    biases: tuple[np.ndarray, ...]
    action_low: np.ndarray
    action_high: np.ndarray

    def __post_init__(self) -> None:
        if not self.weights or len(self.weights) != len(self.biases):
            raise ValueError(f"{len(self.weights)} weight matrices and {len(self.biases)} bias "
                             "vectors; expected one of each per layer, at least one layer")
        for i, (W, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            if W.ndim != 2 or b.shape != (W.shape[0],):
                raise ValueError(f"layer {i}: weight {W.shape} and bias {b.shape} do not fit")
            if i and W.shape[1] != self.weights[i - 1].shape[0]:
                raise ValueError(f"layer {i} reads {W.shape[1]} numbers, layer {i - 1} gives "
                                 f"{self.weights[i - 1].shape[0]}")
        if self.action_low.shape != (self.act_dim,) or self.action_high.shape != (self.act_dim,):
            raise ValueError(f"the action box has shape {self.action_low.shape}, the last layer "
                             f"gives {self.act_dim} actions")

    @property
    def obs_dim(self) -> int:
        return int(self.weights[0].shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.weights[-1].shape[0])

    @property
    def hidden(self) -> tuple[int, ...]:
        """The widths of the hidden layers (Stable-Baselines3's `net_arch`)."""
        return tuple(int(W.shape[0]) for W in self.weights[:-1])

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions for raw observations of shape `... x obs`."""
        h = np.asarray(obs, dtype=np.float32)
        for W, b in zip(self.weights[:-1], self.biases[:-1], strict=True):
            h = np.maximum(h @ W.T + b, 0.0)
        squashed = np.tanh(h @ self.weights[-1].T + self.biases[-1]).astype(np.float64)
        half = (self.action_high - self.action_low) / 2.0
        return self.action_low + half * (squashed + 1.0)

    def actor(self) -> Callable[[np.ndarray], np.ndarray]:
        """a = π(s) for one raw observation `o` (what an episode's step loop calls)."""
        return self.__call__

    def save(self, path: str | Path | BinaryIO, **metadata: str) -> None:
        """Write the layers, the action box and metadata (such as the env id) to a `.npz` of
        plain arrays, no pickle (a path, or a file open for writing)."""
        arrays: dict[str, Any] = {f"meta_{k}": np.array(v) for k, v in metadata.items()}
        for i, (W, b) in enumerate(zip(self.weights, self.biases, strict=True)):
            arrays[f"weight_{i}"], arrays[f"bias_{i}"] = W, b
        np.savez(path, kind=np.array(KIND), layers=np.array(len(self.weights)),
                 action_low=self.action_low, action_high=self.action_high, **arrays)

    @classmethod
    def load(cls, path: str | Path, data: bytes | None = None
             ) -> tuple[MLPPolicy, dict[str, str]]:
        """Read a policy written by `save` (from `data`, the file's bytes, where the caller has
        read them); returns it with its metadata. Pickles are refused."""
        try:
            with np.load(path if data is None else io.BytesIO(data), allow_pickle=False) as f:
                if str(f["kind"]) != KIND:
                    raise ValueError(f"it holds a {str(f['kind'])!r} policy")
                layers = int(f["layers"])
                policy = cls(tuple(_float32(f[f"weight_{i}"]) for i in range(layers)),
                             tuple(_float32(f[f"bias_{i}"]) for i in range(layers)),
                             np.asarray(f["action_low"], np.float64),
                             np.asarray(f["action_high"], np.float64))
                meta = {k[5:]: str(f[k]) for k in f.files if k.startswith("meta_")}
        except (*READ_ERRORS, KeyError, TypeError) as e:
            raise unreadable_policy(path, data, e, "a .npz written by MLPPolicy.save (the "
                                    "final_policy.npz or best_policy.npz of a sac or td3 run)",
                                    "an MLP policy") from e
        return policy, meta


def _float32(a: np.ndarray) -> np.ndarray:
    if a.dtype != np.float32:
        raise ValueError(f"a layer holds {a.dtype} numbers, expected float32")
    return a
