"""Choosing the next query: maximize an acquisition over offsets u = z − θ in a box."""

from __future__ import annotations

import numpy as np

from bps.acquisition.gradient_information import GradientInformation
from bps.optim import minimize_multistart, one_at_a_time


def maximize_in_box(acquisition: GradientInformation, theta: np.ndarray, box: float, sigma: float,
                    restarts: int, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """argmax over z = θ + u, u ∈ [−box, box]^d, by L-BFGS-B from `restarts` starts clip(σ·N(0, I)).

    Returns the best z (`d`) and its acquisition value.
    """
    d = theta.shape[0]

    def negative(u: np.ndarray) -> tuple[float, np.ndarray]:
        value, grad = acquisition.value_and_grad(theta + u)
        return -value, -grad

    starts = sigma * rng.standard_normal((restarts, d))
    bound = np.full(d, box)
    result = minimize_multistart(one_at_a_time(negative), starts, -bound, bound)
    return theta + result.x, -result.value
