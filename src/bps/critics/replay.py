"""A replay buffer of every transition collected so far (ALGORITHM §6), grown on demand.

The transitions live in float32 torch tensors, so a TD step gathers its minibatch without a
NumPy round trip; their normalized observations are cached per normalizer (it is frozen
between iterations) and extended as episodes arrive.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from torch import Tensor

from bps.envs.rollout import Transitions
from bps.errors import CheckpointError, ObservationScaleError
from bps.policies.normalizer import Normalizer
from bps.state import State, check_keys, instance, tensor

F32_MAX = float(np.finfo(np.float32).max)


class Batch(NamedTuple):
    """Observations and actions in the policy's squashed space (−1, 1); shapes `... x b x ·`."""

    obs: Tensor
    actions: Tensor
    rewards: Tensor
    next_obs: Tensor
    terminated: Tensor


class Normalized(NamedTuple):
    """ŝ and ŝ′ of every stored row under one normalizer (float32: (s − μ)/σ)."""

    obs: Tensor
    next_obs: Tensor


def _normalize(states: Tensor, normalizer: Normalizer) -> Tensor:
    shift = torch.as_tensor(normalizer.shift, dtype=states.dtype)
    scale = torch.as_tensor(normalizer.std, dtype=states.dtype)
    return (states - shift) / scale


def _beyond_float32(t: Transitions) -> ObservationScaleError:
    largest = max(float(np.abs(t.observations).max(initial=0.0)),
                  float(np.abs(t.next_observations).max(initial=0.0)))
    what = (f"observations reached magnitude {largest:.3g}" if largest > F32_MAX
            else f"rewards reached magnitude {np.abs(t.rewards).max(initial=0.0):.3g}")
    return ObservationScaleError(
        f"The environment's {what}, beyond the float32 numbers (at most {F32_MAX:.3g}) in "
        "which the critics' replay buffer stores transitions. Scale the environment's "
        "observations and rewards down (e.g. gymnasium.wrappers.TransformObservation and "
        "TransformReward in a module:Class task), or use a method without critics (mpd, ars).")


class ReplayBuffer:
    def __init__(self, obs_dim: int, act_dim: int, capacity: int = 1_000_000) -> None:
        self.capacity, self.size, self.next = capacity, 0, 0
        self.added = 0  # rows ever added (the cache's clock)
        f32 = torch.float32
        self._arrays = Batch(torch.zeros(0, obs_dim, dtype=f32), torch.zeros(0, act_dim, dtype=f32),
                             torch.zeros(0, dtype=f32), torch.zeros(0, obs_dim, dtype=f32),
                             torch.zeros(0, dtype=f32))
        self._cache: tuple[Normalizer, int, Normalized] | None = None

    def state_dict(self) -> State:
        """The stored rows (all allocated, in float32) and the counters; not the cache of
        normalized rows, which is recomputed with the same values."""
        return {"size": self.size, "next": self.next, "added": self.added,
                "arrays": self._arrays._asdict()}

    def load_state_dict(self, state: State) -> None:
        s = check_keys(state, ("size", "next", "added", "arrays"), "the replay buffer")
        arrays = check_keys(s["arrays"], Batch._fields, "the replay buffer's arrays")
        obs_dim, act_dim = self._arrays.obs.shape[1], self._arrays.actions.shape[1]
        length = tensor(arrays["rewards"], (None,), "replay rewards", torch.float32).shape[0]
        shapes = {"obs": (length, obs_dim), "actions": (length, act_dim), "rewards": (length,),
                  "next_obs": (length, obs_dim), "terminated": (length,)}
        for name, shape in shapes.items():
            tensor(arrays[name], shape, f"replay {name}", torch.float32)
        size, next_row, added = (instance(s[k], int, f"replay {k}") for k in ("size", "next",
                                                                             "added"))
        if not (0 <= size <= min(length, self.capacity) and size <= added
                and 0 <= next_row <= length and next_row < max(self.capacity, 1)):
            raise CheckpointError(f"the replay buffer's counters (size {size}, next {next_row}, "
                                  f"added {added}) do not fit its {length} rows of capacity "
                                  f"{self.capacity}")
        self.size, self.next, self.added = size, next_row, added
        self._arrays = Batch(**arrays)
        self._cache = None

    def add(self, t: Transitions, action_low: np.ndarray, action_high: np.ndarray) -> None:
        """Store an episode's transitions (actions mapped back to the squashed space)."""
        u = 2.0 * (t.actions - action_low) / (action_high - action_low) - 1.0
        with np.errstate(over="ignore"):  # an overflow is reported below
            rows = [np.asarray(v, np.float32)
                    for v in (t.observations, u, t.rewards, t.next_observations, t.terminated)]
        if not all(np.isfinite(r).all() for r in rows):
            raise _beyond_float32(t)
        n = len(t.rewards)
        needed = min(self.capacity, self.size + n)
        if needed > len(self._arrays.rewards):
            new = min(self.capacity, max(needed, 2 * len(self._arrays.rewards), 1024))
            self._arrays = Batch(*[torch.cat([a, a.new_zeros((new - len(a),) + a.shape[1:])])
                                   for a in self._arrays])
            self._cache = None
        index = torch.from_numpy((self.next + np.arange(n)) % self.capacity)
        for store, value in zip(self._arrays, rows, strict=True):
            store[index] = torch.from_numpy(value)
        self.next = int((self.next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)
        self.added += n

    def normalized(self, normalizer: Normalizer, dtype: torch.dtype = torch.float32) -> Normalized:
        """ŝ, ŝ′ of all rows in `dtype`; recomputes only the rows added since the last call."""
        cached = self._cache
        length = len(self._arrays.rewards)
        if (cached is None or cached[0] is not normalizer or len(cached[2].obs) != length
                or cached[2].obs.dtype != dtype or self.added - cached[1] > self.capacity):
            view = Normalized(_normalize(self._arrays.obs.to(dtype), normalizer),
                              _normalize(self._arrays.next_obs.to(dtype), normalizer))
        else:
            view, fresh = cached[2], self.added - cached[1]
            if fresh:
                rows = torch.arange(self.next - fresh, self.next) % self.capacity
                view.obs[rows] = _normalize(self._arrays.obs[rows].to(dtype), normalizer)
                view.next_obs[rows] = _normalize(self._arrays.next_obs[rows].to(dtype), normalizer)
        self._cache = (normalizer, self.added, view)
        return view

    def gather(self, index: Tensor, normalizer: Normalizer,
               dtype: torch.dtype = torch.float32) -> Batch:
        """The rows `index` (any shape, e.g. `k x b`) in `dtype`, observations normalized."""
        view = self.normalized(normalizer, dtype)
        a = self._arrays
        return Batch(view.obs[index], a.actions[index].to(dtype), a.rewards[index].to(dtype),
                     view.next_obs[index], a.terminated[index].to(dtype))

    def sample(self, rng: np.random.Generator, shape: tuple[int, ...]) -> Tensor:
        """Uniform indices with replacement of `shape` rows, drawn by NumPy's `rng`."""
        return torch.from_numpy(rng.integers(0, self.size, size=shape))

    def sample_torch(self, generator: torch.Generator, shape: tuple[int, ...],
                     recent_fraction: float = 0.0, recent: int = 0) -> Tensor:
        """Indices of `shape` (`k x b`) rows drawn in torch: uniform over the buffer, except that
        the last `round(recent_fraction · b)` of each row come uniformly from the `recent`
        newest transitions (those of the current center and its neighbours)."""
        index = torch.randint(0, self.size, shape, generator=generator)
        m = int(round(recent_fraction * shape[-1]))
        if m > 0 and recent > 0:
            back = torch.randint(1, min(recent, self.size) + 1, (*shape[:-1], m), generator=generator)
            index[..., shape[-1] - m:] = (self.next - back) % self.capacity
        return index
