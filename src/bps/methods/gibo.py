"""GIBO: gradient-information BO (Müller et al., NeurIPS 2021), ALGORITHM §4–5."""

from __future__ import annotations

import math

import numpy as np

from bps.acquisition.gradient_information import GIBOAcquisition, GradientInformation
from bps.gp.means import ConstantMean, MeanFunction
from bps.gp.model import GradientGP
from bps.methods.base import Metrics
from bps.methods.local_bo import LocalBO


class GIBO(LocalBO):
    name = "gibo"

    def mean_function(self) -> MeanFunction:
        return ConstantMean()

    def acquisition(self, gp: GradientGP, theta: np.ndarray) -> GradientInformation:
        return GIBOAcquisition(gp, theta)

    def step(self, gp: GradientGP, theta: np.ndarray) -> tuple[np.ndarray, Metrics]:
        """θ ← θ + lr·(μ′/‖μ′‖)⊙ℓ, ℓ the kernel's effective lengthscales ℓ_j·√d."""
        post = gp.gradient_posterior(theta)
        lengthscale = gp.hypers.lengthscale * math.sqrt(theta.shape[0])
        direction = post.mean / max(float(np.linalg.norm(post.mean)), 1e-300)
        return theta + self.config.bo.gibo_lr * direction * lengthscale, {
            "gradient/norm": float(np.linalg.norm(post.mean))}
