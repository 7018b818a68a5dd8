"""How ABS's prior mean steers its step: the GP with the mean frozen flat at m(θ), and the turn
between the two steps (ALGORITHM §5)."""

from __future__ import annotations

import numpy as np

from bps.gp.means import ZeroMean
from bps.gp.model import GradientGP, GradientPosterior

Metrics = dict[str, float]


def flat_prior(gp: GradientGP, theta: np.ndarray) -> GradientGP:
    """The same GP (data, hyperparameters) with its prior mean frozen at m(θ): a flat mean as in
    MPD, so ∇m = 0."""
    flat_level = gp.hypers.constant + float(gp.mean(theta[None])[0])
    return GradientGP(gp.X, gp.y, ZeroMean(), gp.hypers._replace(constant=flat_level))


def critic_turn(gp: GradientGP, theta: np.ndarray, posterior: GradientPosterior,
                direction: np.ndarray) -> Metrics:
    """How the prior mean steers the step at θ: |∇m(θ)| against the data's part |∂K·α| of
    μ′ = ∇m(θ) + ∂K·α (`posterior`), and the cosine between the step direction v* = Σ′⁻¹μ′ and
    the one the same GP (data, hyperparameters) gives with its prior mean frozen at m(θ), a
    flat mean as in MPD. A cosine near 1: the critics barely turned the step; below 0: they
    reversed it."""
    flat_direction = flat_prior(gp, theta).ascent(theta).direction
    data = gp.grad_cross(theta) @ gp.alpha
    prior = posterior.mean - data  # ∇m(θ), without differentiating the critics again
    norms = float(np.linalg.norm(direction)) * float(np.linalg.norm(flat_direction))
    return {"step/prior_gradient_norm": float(np.linalg.norm(prior)),
            "step/data_gradient_norm": float(np.linalg.norm(data)),
            "step/cosine_with_flat_prior": float(direction @ flat_direction) / max(norms, 1e-300)}
