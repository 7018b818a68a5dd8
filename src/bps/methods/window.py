"""The window: the last n data points local BO fits its GP on (ALGORITHM §7).

Each point is one policy θ played for the window (a center's E rollouts, a design policy's or a
query's one) with its measured objective; ABS's points also carry what its critics score them
on. A point that slides out of the window takes all of it along.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np

from bps.critics.state_sample import StateSample
from bps.errors import CheckpointError
from bps.policies.normalizer import Normalizer
from bps.state import array, instance


@dataclass(frozen=True, eq=False)
class Point:
    """One datum: θ (`d`), the mean objective of its episodes and, for a center's E rollouts,
    their standard deviation (`noise`; None for a one-episode datum)."""

    theta: np.ndarray
    objective: float
    noise: float | None


@dataclass(frozen=True, eq=False)
class CriticPoint(Point):
    """A datum as ABS's critics score it: also its number (`serial`, unique in the run), its
    own visited states (`sample`, and the sub-sample `validation_sample` for R² where
    --abs.validation-states asks for one), the normalizer it was played under and the number of
    transitions its episodes added to the replay."""

    serial: int
    sample: StateSample
    validation_sample: StateSample | None
    normalizer: Normalizer
    transitions: int

    @property
    def scored_states(self) -> StateSample:
        """The states its R² is validated on: the validation sub-sample where there is one."""
        return self.sample if self.validation_sample is None else self.validation_sample


class Window:
    """The newest `size` points, oldest first; adding one more drops the oldest."""

    def __init__(self, size: int) -> None:
        self.size = size
        self._points: deque[Point] = deque(maxlen=size)

    def add(self, point: Point) -> None:
        self._points.append(point)

    def __len__(self) -> int:
        return len(self._points)

    def __iter__(self) -> Iterator[Point]:
        return iter(self._points)

    @property
    def points(self) -> list[Point]:
        return list(self._points)

    @property
    def last(self) -> Point:
        """The newest point."""
        return self._points[-1]

    @property
    def X(self) -> np.ndarray:
        """The points' θ, `n x d`."""
        return np.stack([p.theta for p in self._points])

    @property
    def y(self) -> np.ndarray:
        """The points' objectives, `n`."""
        return np.array([p.objective for p in self._points])

    def noise_std(self, floor: float) -> float:
        """σ̂: the mean spread of the window's center rollouts (`floor` before any)."""
        noises = [p.noise for p in self._points if p.noise is not None]
        return float(np.mean(noises)) if noises else floor

    def replace(self, points: list[Point]) -> None:
        """Hold `points` (at most `size`, oldest first) instead (a restored state's)."""
        assert len(points) <= self.size, "a window holds at most its size"
        self._points = deque(points, maxlen=self.size)


P = TypeVar("P", bound=Point)


def checked_point(value: Any, kind: type[P], dim: int, owner: str) -> P:
    """`value`, checked to be a `kind` point of a restored state with a θ of `dim` numbers."""
    if type(value) is not kind:
        raise CheckpointError(f"{owner} is a {type(value).__name__}, expected a {kind.__name__}")
    array(value.theta, (dim,), f"{owner}.theta")
    instance(value.objective, float, f"{owner}.objective")
    if value.noise is not None:
        instance(value.noise, float, f"{owner}.noise")
    return value
