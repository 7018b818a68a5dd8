"""GIBO's step (ALGORITHM §5): θ ← θ + lr·(μ′/‖μ′‖)⊙ℓ, ℓ the kernel's lengthscales ℓ_j·√d."""

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from bps.configure import make_config
from bps.methods.gibo import GIBO
from tests.methods import oracle
from tests.methods.helpers import spec


def gibo(lr):
    config = make_config("gibo", "inverted-pendulum")
    return GIBO(config.replace(bo=dataclasses.replace(config.bo, gibo_lr=lr)), spec(), seed=0)


def test_step_by_hand():
    # μ′ = (3, −4): unit (0.6, −0.8); ℓ = (0.1, 0.2) in d = 2 scales to (0.1√2, 0.2√2)
    gp = SimpleNamespace(gradient_posterior=lambda theta: SimpleNamespace(mean=np.array([3.0, -4.0])),
                         hypers=SimpleNamespace(lengthscale=np.array([0.1, 0.2])))
    theta, metrics = gibo(0.5).step(gp, np.array([1.0, 1.0]))
    np.testing.assert_allclose(theta, [1 + 0.5 * 0.6 * 0.1 * math.sqrt(2),
                                       1 - 0.5 * 0.8 * 0.2 * math.sqrt(2)], rtol=1e-12)
    assert metrics["gradient/norm"] == pytest.approx(5.0)


def test_step_on_a_real_gp_matches_the_independent_gradient():
    theta = np.array([0.01, -0.005])
    mu, _ = oracle.gradient_posterior(theta)
    expected = theta + 0.5 * mu / np.linalg.norm(mu) * oracle.HYPERS.lengthscale * math.sqrt(2)
    stepped, metrics = gibo(0.5).step(oracle.small_gp(), theta)
    np.testing.assert_allclose(stepped, expected, rtol=1e-9)
    assert metrics["gradient/norm"] == pytest.approx(np.linalg.norm(mu), rel=1e-9)
