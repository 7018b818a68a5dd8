"""Observation normalization of ARS "V2": running mean and std, frozen between updates."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from bps.errors import ObservationScaleError

STD_FLOOR = 1e-6


class Normalizer(NamedTuple):
    """Running statistics of observations (Chan et al.'s weighted merge of Welford moments).

    `n` is the number of states seen; `mean` and `m2` (sum of squared deviations) have the
    observation's shape `o`. With no data the normalizer is the identity.
    """

    n: float
    mean: np.ndarray
    m2: np.ndarray

    @classmethod
    def identity(cls, obs_dim: int) -> Normalizer:
        return cls(0.0, np.zeros(obs_dim), np.zeros(obs_dim))

    @property
    def std(self) -> np.ndarray:
        if self.n < 2:
            return np.ones_like(self.mean)
        return np.maximum(np.sqrt(self.m2 / self.n), STD_FLOOR)

    @property
    def shift(self) -> np.ndarray:
        return self.mean if self.n >= 2 else np.zeros_like(self.mean)

    def update(self, states: np.ndarray) -> Normalizer:
        """Merge a batch `states` (`b x o`) into the statistics; returns a new normalizer."""
        states = np.asarray(states, dtype=np.float64).reshape(-1, self.mean.shape[0])
        n_b = float(states.shape[0])
        if n_b == 0:
            return self
        with np.errstate(over="ignore", invalid="ignore"):  # an overflow is reported below
            mean_b = states.mean(axis=0)
            m2_b = ((states - mean_b) ** 2).sum(axis=0)
            total = self.n + n_b
            delta = mean_b - self.mean
            mean = self.mean + delta * (n_b / total)
            m2 = self.m2 + m2_b + delta**2 * (self.n * n_b / total)
        if not (np.isfinite(mean).all() and np.isfinite(m2).all()):
            raise _overflow(states)
        return Normalizer(total, mean, m2)

    def __call__(self, states: np.ndarray) -> np.ndarray:
        """ŝ = (s − μ)/σ for `states` of shape `... x o`."""
        return (states - self.shift) / self.std


def _overflow(states: np.ndarray) -> ObservationScaleError:
    finite = states[np.isfinite(states)]
    largest = float(np.abs(finite).max()) if finite.size else math.inf
    return ObservationScaleError(
        f"The environment's observations reached magnitude {largest:.3g}, and BPS's observation "
        "normalizer overflowed computing their running spread (squares and sums beyond "
        f"float64's largest number, {np.finfo(np.float64).max:.3g}); the NaN or inf would reach "
        "the policy's actions. Turn normalization off (--env.no-normalize-observations; for "
        "ARS, a variant without v2, e.g. --ars.variant v1-t), or scale the environment's "
        "observations down (e.g. gymnasium.wrappers.TransformObservation in a module:Class "
        "task).")
