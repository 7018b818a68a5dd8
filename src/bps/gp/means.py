"""Prior mean functions of the GP over returns. The GP takes one as a component.

A mean function maps `X` (`n x d`, float64) to `n` values and gives its gradient at a point.
The constant c of MPD's mean is a GP hyperparameter; `learns_constant` says whether the GP
should fit it (in the box [−1, 1]) on top of the values given here.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class MeanFunction(Protocol):
    learns_constant: bool

    def __call__(self, X: np.ndarray) -> np.ndarray:
        """m(X): `n x d` → `n`."""
        ...

    def gradient(self, x: np.ndarray) -> np.ndarray:
        """∇m(x): `d` → `d`."""
        ...


class ConstantMean:
    """m(x) = c, with c fitted with the other hyperparameters (MPD, GIBO)."""

    learns_constant = True

    def __call__(self, X: np.ndarray) -> np.ndarray:
        return np.zeros(X.shape[0])

    def gradient(self, x: np.ndarray) -> np.ndarray:
        return np.zeros_like(x)


class ZeroMean(ConstantMean):
    """m(x) = 0, with no constant fitted."""

    learns_constant = False
