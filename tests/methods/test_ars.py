"""ARS's update against hand-worked cases (ALGORITHM §8):
θ ← θ + α/(b σ_R) Σ_{top b} (r⁺ − r⁻) δ, with antithetic queries θ ± σδ."""

import dataclasses
import math

import numpy as np
import pytest

from bps.configure import make_config
from bps.methods.ars import ARS
from tests.methods.helpers import episode, spec

# three directions in d = 2 with r⁺ and r⁻ chosen so that max(r⁺, r⁻) = (0.5, 0.4, 0.35):
# the top b = 2 are directions 0 and 1, direction 2 is only used without -t
DELTAS = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
R_PLUS, R_MINUS = [0.5, 0.1, 0.35], [0.2, 0.4, 0.25]


def ars(variant, top_b=2, theta=(0.0, 0.0)):
    config = make_config("ars", "inverted-pendulum")
    config = config.replace(ars=dataclasses.replace(config.ars, variant=variant, step_size=0.02,
                                                    noise=0.1, directions=3, top_b=top_b))
    method = ARS(config, spec(), seed=0)
    method.theta = np.array(theta)
    return method


def tell(method, states=None):
    """Play the hand-made directions: episodes in the order of ask (δ₀⁺, δ₀⁻, δ₁⁺, ...)."""
    method.ask()
    method.deltas = DELTAS.copy()
    returns = [r for pair in zip(R_PLUS, R_MINUS, strict=True) for r in pair]
    groups = [[episode(r, None if states is None else states[i])] for i, r in enumerate(returns)]
    return method.tell(groups)


def test_queries_are_antithetic_around_the_center():
    method = ars("v1", theta=(0.3, -0.2))
    request = method.ask()
    assert request.episodes == 1 and request.ends_iteration and len(request.policies) == 6
    for i, delta in enumerate(method.deltas):
        np.testing.assert_allclose(request.policies[2 * i].theta, [0.3, -0.2] + 0.1 * delta)
        np.testing.assert_allclose(request.policies[2 * i + 1].theta, [0.3, -0.2] - 0.1 * delta)


def test_v1_t_update_uses_the_top_two_directions():
    method = ars("v1-t", theta=(1.0, 2.0))
    metrics = tell(method)
    # top 2: (r⁺ − r⁻) = 0.3 along δ₀ and −0.3 along δ₁; σ_R over {0.5, 0.2, 0.1, 0.4}:
    # mean 0.3, squared deviations 0.04 + 0.01 + 0.04 + 0.01 → σ_R = √(0.1/4)
    sigma_R = math.sqrt(0.1 / 4)
    step = 0.02 / (2 * sigma_R) * np.array([0.3, -0.3])
    np.testing.assert_allclose(method.theta, [1.0, 2.0] + step, rtol=1e-12)
    assert metrics["ars/return_std"] == pytest.approx(sigma_R)
    assert metrics["step/norm"] == pytest.approx(0.02 / (2 * sigma_R) * 0.3 * math.sqrt(2))
    assert metrics["ars/mean_objective"] == pytest.approx(1.8 / 6)
    assert method.normalizer.n == 0  # V1: no observation normalization


def test_v1_update_uses_every_direction():
    method = ars("v1")
    tell(method)
    # all 3: 0.3·δ₀ − 0.3·δ₁ + 0.1·δ₂ = (0.4, −0.2); σ_R over all six returns (mean 0.3):
    # squared deviations 0.04 + 0.01 + 0.04 + 0.01 + 0.0025 + 0.0025 = 0.105
    sigma_R = math.sqrt(0.105 / 6)
    np.testing.assert_allclose(method.theta, 0.02 / (3 * sigma_R) * np.array([0.4, -0.2]),
                               rtol=1e-12)


def test_top_b_equal_to_the_directions_makes_t_the_plain_variant():
    full, plain = ars("v1-t", top_b=3), ars("v1")
    tell(full), tell(plain)
    np.testing.assert_array_equal(full.theta, plain.theta)


def test_v2_t_updates_the_normalizer_after_the_step_with_every_visited_state():
    states = [np.array([[float(i), 2.0 * i]]) for i in range(6)]  # one state per episode
    method = ars("v2-t")
    before = method.policy(np.zeros(2))
    tell(method, states)
    # the same step as V1-t: the step uses the normalizer the queries were played with
    sigma_R = math.sqrt(0.1 / 4)
    np.testing.assert_allclose(method.theta, 0.02 / (2 * sigma_R) * np.array([0.3, -0.3]))
    # states (i, 2i) for i = 0..5: mean (2.5, 5), population variance 17.5/6 and 4 times that
    assert method.normalizer.n == 6
    np.testing.assert_allclose(method.normalizer.shift, [2.5, 5.0])
    np.testing.assert_allclose(method.normalizer.std, np.sqrt([17.5 / 6, 4 * 17.5 / 6]))
    assert before.normalizer.n == 0  # policies already handed out keep their normalizer
