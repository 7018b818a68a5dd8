"""MPD and GIBO acquisitions against brute force (condition the GP on y_z), their analytic
gradients against finite differences, and the box optimization against a grid."""

import numpy as np
import pytest

from bps.acquisition import GIBOAcquisition, MPDAcquisition, maximize_in_box
from bps.gp import GradientGP, Hyperparameters, ZeroMean
from tests.gp.test_model import make_gp


def conditioned(gp, z, y_z):
    """The same GP (same hyperparameters) with the extra datum (z, y_z)."""
    return GradientGP(np.vstack([gp.X, z]), np.append(gp.y, y_z), gp.mean, gp.hypers)


def test_mpd_matches_monte_carlo_expectation():
    gp, rng = make_gp(d=4, n=10, seed=1)
    theta = 0.01 * rng.standard_normal(4)
    acq = MPDAcquisition(gp, theta)
    for _ in range(2):
        z = theta + 0.03 * rng.standard_normal(4)
        mean, var = gp.predict(z[None, :])
        sd = np.sqrt(var[0] + gp.hypers.noise**2)
        samples = []
        for y_z in mean[0] + sd * rng.standard_normal(2000):
            post = conditioned(gp, z, y_z).gradient_posterior(theta)
            samples.append(post.mean @ np.linalg.solve(post.covariance, post.mean))
        mc = np.array(samples)
        assert abs(acq(z[None, :])[0] - mc.mean()) < 4 * mc.std() / np.sqrt(len(mc))


def test_gradient_covariance_after_z_does_not_depend_on_y_z():
    gp, _ = make_gp(d=3, n=8, seed=2)
    theta, z = np.zeros(3), 0.02 * np.ones(3)
    a = conditioned(gp, z, 0.3).gradient_posterior(theta).covariance
    b = conditioned(gp, z, -2.0).gradient_posterior(theta).covariance
    np.testing.assert_allclose(a, b, atol=1e-12)
    c, s2 = MPDAcquisition(gp, theta).covariance(z[None, :])
    Sigma = gp.gradient_posterior(theta).covariance
    np.testing.assert_allclose(Sigma - np.outer(c[0], c[0]) / s2[0], a, rtol=1e-8, atol=1e-12)


def test_gibo_is_the_trace_reduction():
    gp, rng = make_gp(d=3, n=8, seed=3)
    theta = np.zeros(3)
    Z = 0.03 * rng.standard_normal((5, 3))
    before = np.trace(gp.gradient_posterior(theta).covariance)
    expected = [before - np.trace(conditioned(gp, z, 0.0).gradient_posterior(theta).covariance)
                for z in Z]
    np.testing.assert_allclose(GIBOAcquisition(gp, theta)(Z), expected, rtol=1e-7, atol=1e-12)


@pytest.mark.parametrize("cls", [MPDAcquisition, GIBOAcquisition])
def test_acquisition_gradient_matches_finite_differences(cls):
    gp, rng = make_gp(d=5, n=12, seed=4)
    theta = 0.01 * rng.standard_normal(5)
    acq = cls(gp, theta)
    z = theta + 0.02 * rng.standard_normal(5)
    value, grad = acq.value_and_grad(z)
    assert value == pytest.approx(acq(z[None, :])[0], rel=1e-12)
    h = 1e-7
    fd = np.array([(acq.value_and_grad(z + h * e)[0] - acq.value_and_grad(z - h * e)[0]) / (2 * h)
                   for e in np.eye(5)])
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())


def test_maximize_in_box_beats_a_grid_and_stays_in_the_box():
    rng = np.random.default_rng(0)
    X = 0.05 * rng.standard_normal((10, 2))
    gp = GradientGP(X, X.sum(-1), ZeroMean(), Hyperparameters(np.array([0.05, 0.05]), 1.0, 0.01, 0.0))
    theta = np.zeros(2)
    acq = MPDAcquisition(gp, theta)
    z, value = maximize_in_box(acq, theta, 0.1, 0.02, 16, np.random.default_rng(1))
    assert np.all(np.abs(z) <= 0.1 + 1e-12)
    g = np.linspace(-0.1, 0.1, 81)
    grid = np.stack(np.meshgrid(g, g), -1).reshape(-1, 2)
    assert value >= acq(grid).max() - 1e-6
    assert value == pytest.approx(acq(z[None, :])[0], rel=1e-10)


@pytest.mark.parametrize("cls", [MPDAcquisition, GIBOAcquisition])
def test_a_batch_of_candidates_gets_the_bits_each_would_get_alone(cls):
    gp, rng = make_gp(d=7, n=15, seed=5)
    theta = 0.01 * rng.standard_normal(7)
    acq = cls(gp, theta)
    Z = theta + 0.02 * rng.standard_normal((9, 7))
    values, grads = acq.values_and_grads(Z)
    for z, value, grad in zip(Z, values, grads, strict=True):
        alone_value, alone_grad = acq.values_and_grads(z[None, :])
        assert value == alone_value[0]
        np.testing.assert_array_equal(grad, alone_grad[0])
