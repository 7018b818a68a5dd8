"""θ's layout and θ₀: where each weight of the hidden layer sits in θ, and where a run starts."""

import numpy as np
import pytest
import torch

from bps.policies.shape import HIDDEN_INIT_STREAM, PolicyShape


@pytest.mark.parametrize("obs,act,hidden,d", [(4, 1, 0, 4), (11, 3, 0, 33),
                                              (11, 3, 16, 16 * 11 + 16 + 3 * 16), (8, 2, 1, 11)])
def test_d_counts_every_weight(obs, act, hidden, d):
    assert PolicyShape(obs, act, hidden).dim == d


def test_the_layers_are_read_from_theta_in_the_documented_order_for_numpy_and_torch():
    o, a, h = 3, 2, 4
    rng = np.random.default_rng(0)
    W1, b1, W2 = rng.normal(size=(h, o)), rng.normal(size=h), rng.normal(size=(a, h))
    theta = np.concatenate([W1.ravel(), b1, W2.ravel()])  # [vec(W₁) row-major, b₁, vec(W₂)]
    shape = PolicyShape(o, a, h)
    for read in (shape.layers(theta), shape.layers(torch.as_tensor(theta))):
        np.testing.assert_array_equal(np.asarray(read.W1), W1)
        np.testing.assert_array_equal(np.asarray(read.b1), b1)
        np.testing.assert_array_equal(np.asarray(read.W2), W2)
    batch = np.stack([theta, 2 * theta, -theta])  # `q x d` reads as q policies
    read = shape.layers(batch)
    assert read.W1.shape == (3, h, o) and read.b1.shape == (3, h) and read.W2.shape == (3, a, h)
    np.testing.assert_array_equal(read.W2[1], 2 * W2)
    W = rng.normal(size=(a, o))
    np.testing.assert_array_equal(PolicyShape(o, a).linear(W.ravel()), W)


def test_theta_0_is_zero_for_the_linear_policy_and_a_random_hidden_layer_otherwise():
    np.testing.assert_array_equal(PolicyShape(11, 3).initial(5), np.zeros(33))
    o, a, h = 20, 3, 500
    shape = PolicyShape(o, a, h)
    theta = shape.initial(5)
    W1, b1, W2 = shape.layers(theta)
    assert np.all(b1 == 0) and np.all(W2 == 0)
    # W₁ ~ N(0, 1/o): 10,000 draws give the standard deviation to about 1 %
    assert np.std(W1) == pytest.approx(1 / np.sqrt(o), rel=0.03)
    assert abs(np.mean(W1)) < 4 / np.sqrt(o * W1.size)
    np.testing.assert_array_equal(theta, shape.initial(5))  # from the seed alone
    assert not np.array_equal(theta, shape.initial(6))
    stream = np.random.default_rng(np.random.SeedSequence(entropy=5, spawn_key=(HIDDEN_INIT_STREAM,)))
    np.testing.assert_array_equal(W1, stream.normal(0.0, 1 / np.sqrt(o), (h, o)))
