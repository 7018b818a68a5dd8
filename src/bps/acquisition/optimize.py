"""Choosing the next query: maximize an acquisition over offsets u = z − θ in a box."""

from __future__ import annotations

import numpy as np

from bps.acquisition.gradient_information import GradientInformation
from bps.optim import Pruning, minimize_multistart


def maximize_in_box(acquisition: GradientInformation, theta: np.ndarray, box: float, sigma: float,
                    restarts: int, rng: np.random.Generator, ftol: float | None = None,
                    pruning: Pruning | None = None) -> tuple[np.ndarray, float]:
    """argmax over z = θ + u, u ∈ [−box, box]^d, by L-BFGS-B from `restarts` starts clip(σ·N(0, I)).

    `ftol` and `pruning` as in `minimize_multistart`. Returns the best z (`d`) and its
    acquisition value.
    """
    d = theta.shape[0]

    def negative(U: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, grads = acquisition.values_and_grads(theta + U)
        return -values, -grads

    starts = sigma * rng.standard_normal((restarts, d))
    bound = np.full(d, box)
    result = minimize_multistart(negative, starts, -bound, bound, ftol=ftol, pruning=pruning)
    return theta + result.x, -result.value
