"""MPD: maximize the probability of descent (Nguyen et al., NeurIPS 2022), ALGORITHM §4–5."""

from __future__ import annotations

import numpy as np

from bps.acquisition.gradient_information import GradientInformation, MPDAcquisition
from bps.gp.means import ConstantMean, MeanFunction
from bps.gp.model import GradientGP
from bps.methods.base import Metrics
from bps.methods.local_bo import LocalBO


def mpd_walk(gp: GradientGP, theta: np.ndarray, step: float, threshold: float,
             max_steps: int) -> tuple[np.ndarray, Metrics]:
    """x ← x + step·v*/‖v*‖ on the fixed GP while the ascent probability P(x) > threshold."""
    x, steps = theta.copy(), 0
    ascent = gp.ascent(x)
    first = ascent.probability
    while steps < max_steps and ascent.probability > threshold:
        x = x + step * ascent.direction / np.linalg.norm(ascent.direction)
        steps += 1
        ascent = gp.ascent(x)
    return x, {"ascent/probability": first, "ascent/final_probability": ascent.probability,
               "ascent/walk_steps": float(steps)}


class MPD(LocalBO):
    name = "mpd"

    def mean_function(self) -> MeanFunction:
        return ConstantMean()

    def acquisition(self, gp: GradientGP, theta: np.ndarray) -> GradientInformation:
        return MPDAcquisition(gp, theta)

    def step(self, gp: GradientGP, theta: np.ndarray) -> tuple[np.ndarray, Metrics]:
        bo = self.config.bo
        return mpd_walk(gp, theta, bo.mpd_step, bo.mpd_probability, bo.mpd_max_steps)
