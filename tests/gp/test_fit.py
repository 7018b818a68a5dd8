"""The marginal likelihood against GPyTorch, its analytic gradient against finite differences,
and the multi-start fit inside its box."""

import math

import gpytorch
import numpy as np
import pytest
import torch

from bps.gp import ConstantMean, GradientGP
from bps.gp.fit import (
    HyperparameterBounds,
    Hyperparameters,
    negative_log_likelihood,
    negative_log_likelihood_batch,
)
from bps.gp.model import FitOptions


def data(d=6, n=15, seed=0):
    rng = np.random.default_rng(seed)
    X = 0.03 * rng.standard_normal((n, d)) + 0.5  # away from the origin on purpose
    return X, np.cos(15 * X).sum(-1) * 0.05 + 0.01 * rng.standard_normal(n), rng


def test_nll_matches_gpytorch_exact_marginal_likelihood():
    X, y, rng = data()
    n, d = X.shape
    h = Hyperparameters(0.01 + 0.04 * rng.random(d), 0.3, 0.02, 0.1)
    ours, _ = negative_log_likelihood(h.pack(), X, y)
    kernel = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=d)).double()
    kernel.base_kernel.lengthscale = torch.tensor(h.lengthscale * math.sqrt(d))
    kernel.outputscale = torch.tensor(h.outputscale**2)
    with torch.no_grad():
        K = kernel(torch.tensor(X)).to_dense() + h.noise**2 * torch.eye(n)
        dist = torch.distributions.MultivariateNormal(torch.full((n,), h.constant), K)
        expected = -float(dist.log_prob(torch.tensor(y)))
    assert ours == pytest.approx(expected, rel=1e-6)  # GPyTorch computes distances in its own way


def test_nll_gradient_matches_finite_differences():
    X, y, rng = data()
    h = Hyperparameters(0.01 + 0.04 * rng.random(X.shape[1]), 0.3, 0.02, 0.1)
    p = h.pack()
    _, grad = negative_log_likelihood(p, X, y)
    eps = 1e-6
    fd = np.array([(negative_log_likelihood(p + eps * e, X, y)[0]
                    - negative_log_likelihood(p - eps * e, X, y)[0]) / (2 * eps)
                   for e in np.eye(len(p))])
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6)


def test_fit_stays_in_box_and_beats_random_points_of_it():
    X, y, rng = data()
    gp = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.005, 0.05), 0.01, 32), rng)
    h = gp.hypers
    bounds = HyperparameterBounds.from_data((0.005, 0.05), float(y.std()), 0.01, True, 1e-4)
    assert np.all(h.lengthscale >= 0.005 - 1e-12) and np.all(h.lengthscale <= 0.05 + 1e-12)
    assert bounds.noise[0] - 1e-12 <= h.noise <= bounds.noise[1] + 1e-12
    assert bounds.outputscale[0] - 1e-12 <= h.outputscale <= bounds.outputscale[1] + 1e-12
    assert -1 <= h.constant <= 1
    lo, hi = bounds.packed(X.shape[1])
    fitted, _ = negative_log_likelihood(h.pack(), X, y)
    random = [negative_log_likelihood(lo + rng.random(len(lo)) * (hi - lo), X, y)[0]
              for _ in range(200)]
    assert fitted <= min(random)


def test_fit_is_deterministic_given_the_generator():
    X, y, _ = data()
    a = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.005, 0.05), 0.01, 8), np.random.default_rng(3))
    b = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.005, 0.05), 0.01, 8), np.random.default_rng(3))
    np.testing.assert_array_equal(a.hypers.pack(), b.hypers.pack())


def test_warm_start_is_one_more_start_and_keeps_a_found_optimum():
    X, y, _ = data(d=8, n=20, seed=1)  # a window where single random starts miss the optimum
    best = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.005, 0.05), 0.01, 32), np.random.default_rng(0))
    cold = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.005, 0.05), 0.01, 1), np.random.default_rng(1))
    warm = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.005, 0.05), 0.01, 1,
                                                           warm_start=best.hypers),
                          np.random.default_rng(1))
    nll = {name: negative_log_likelihood(gp.hypers.pack(), X, y)[0]
           for name, gp in [("best", best), ("cold", cold), ("warm", warm)]}
    assert nll["warm"] <= min(nll["cold"], nll["best"] + 1e-6)
    assert nll["cold"] > nll["best"] + 1e-3  # one random start alone does not find it here


def test_batched_nll_equals_the_nll_row_by_row_and_marks_a_failed_row():
    X, y, rng = data()
    P = np.stack([Hyperparameters(0.01 + 0.04 * rng.random(X.shape[1]), 0.3, 0.02, 0.1).pack()
                  for _ in range(4)])
    P[2, -2] = np.nan  # a noise that makes K unusable
    values, grads = negative_log_likelihood_batch(P, X, y)
    assert np.isnan(values[2]) and np.isfinite(values[[0, 1, 3]]).all()
    for i in (0, 1, 3):
        value, grad = negative_log_likelihood(P[i], X, y)
        assert values[i] == value  # the same arithmetic, bit for bit
        np.testing.assert_array_equal(grads[i], grad)
