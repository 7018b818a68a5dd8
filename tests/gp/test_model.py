"""The gradient posterior against autograd (an independent torch oracle) and finite differences,
with a non-constant mean."""

import math

import numpy as np
import pytest
import torch

from bps.gp import GradientGP, Hyperparameters


class QuadraticMean:
    """m(x) = aᵀx + ½ xᵀBx, a mean with a known gradient (a stand-in for the advantage mean)."""

    learns_constant = False

    def __init__(self, d: int, rng: np.random.Generator) -> None:
        self.a = rng.standard_normal(d)
        M = rng.standard_normal((d, d))
        self.B = 0.5 * (M + M.T)

    def __call__(self, X):
        return X @ self.a + 0.5 * ((X @ self.B) * X).sum(-1)

    def gradient(self, x):
        return self.a + self.B @ x


def make_gp(d=5, n=12, seed=0, mean=None):
    rng = np.random.default_rng(seed)
    X = 0.05 * rng.standard_normal((n, d))
    y = np.sin(10 * X).sum(-1) + 0.01 * rng.standard_normal(n)
    h = Hyperparameters(0.02 + 0.03 * rng.random(d), 0.7, 0.05, 0.1)
    return GradientGP(X, y, mean or QuadraticMean(d, rng), h), rng


def torch_kernel(A, B, ls, sf):
    """k(a, b) = σ_f² exp(−½ Σ (a−b)²/(ℓ² d)) written directly, as an oracle."""
    d = A.shape[-1]
    diff = A[:, None, :] - B[None, :, :]
    return sf**2 * torch.exp(-0.5 * (diff**2 / (torch.as_tensor(ls) ** 2 * d)).sum(-1))


def torch_posterior_mean(gp, z):
    X = torch.as_tensor(gp.X)
    k = torch_kernel(z[None, :], X, gp.hypers.lengthscale, gp.hypers.outputscale)[0]
    m = z @ torch.as_tensor(gp.mean.a) + 0.5 * z @ torch.as_tensor(gp.mean.B) @ z
    return m + gp.hypers.constant + k @ torch.as_tensor(gp.alpha)


def test_gradient_mean_matches_autograd_and_finite_differences():
    gp, rng = make_gp()
    x = 0.03 * rng.standard_normal(5)
    mu_grad = gp.gradient_posterior(x).mean
    xt = torch.tensor(x, requires_grad=True)
    (auto,) = torch.autograd.grad(torch_posterior_mean(gp, xt), xt)
    np.testing.assert_allclose(mu_grad, auto.numpy(), rtol=1e-10, atol=1e-10)
    h = 1e-6
    mean = lambda z: gp.predict(z[None, :])[0][0]  # noqa: E731
    fd = np.array([(mean(x + h * e) - mean(x - h * e)) / (2 * h) for e in np.eye(5)])
    np.testing.assert_allclose(mu_grad, fd, rtol=1e-6, atol=1e-6)
    # ∇m is really in it: the GP correction alone differs from the total
    assert np.linalg.norm(gp.mean.gradient(x)) > 0.1 * np.linalg.norm(mu_grad)


def test_gradient_posterior_uses_residuals_of_the_mean():
    """α is fitted to y − m(X) − c: a GP whose mean explains y exactly has no correction."""
    gp, rng = make_gp(d=3)
    exact = GradientGP(gp.X, gp.mean(gp.X) + gp.hypers.constant, gp.mean, gp.hypers)
    np.testing.assert_allclose(exact.alpha, 0.0, atol=1e-12)
    x = 0.01 * rng.standard_normal(3)
    np.testing.assert_allclose(exact.gradient_posterior(x).mean, gp.mean.gradient(x), atol=1e-12)


def test_gradient_covariance_matches_autograd_of_kernel():
    gp, rng = make_gp(d=4)
    x = 0.03 * rng.standard_normal(4)
    Sigma = gp.gradient_posterior(x).covariance
    ls, sf = gp.hypers.lengthscale, gp.hypers.outputscale
    xt = torch.tensor(x)

    def k(a, b):
        return torch_kernel(a[None, :], b[None, :], ls, sf)[0, 0]

    def dk_da(a, b):
        return torch.autograd.functional.jacobian(lambda u: k(u, b), a, create_graph=True)

    H = torch.autograd.functional.jacobian(lambda b: dk_da(xt, b), xt).numpy()
    dK = np.stack([torch.autograd.functional.jacobian(lambda u, Xi=Xi: k(u, torch.tensor(Xi)), xt).numpy()
                   for Xi in gp.X], 1)
    K = gp.kernel(gp.X, gp.X) + gp.hypers.noise**2 * np.eye(len(gp.X))
    np.testing.assert_allclose(Sigma, H - dK @ np.linalg.solve(K, dK.T), rtol=1e-8, atol=1e-10)


def test_gradient_covariance_matches_finite_difference_of_value_posterior():
    """Var of the central difference (f(x+he_i) − f(x−he_i))/2h → Σ′_ii as h → 0."""
    gp, rng = make_gp(d=3)
    x = 0.02 * rng.standard_normal(3)
    Sigma = gp.gradient_posterior(x).covariance
    h = 1e-4
    K = gp.kernel(gp.X, gp.X) + gp.hypers.noise**2 * np.eye(len(gp.X))
    for i in range(3):
        Z = np.stack([x + h * np.eye(3)[i], x - h * np.eye(3)[i]])
        kXZ = gp.kernel(gp.X, Z)
        cov = gp.kernel(Z, Z) - kXZ.T @ np.linalg.solve(K, kXZ)
        w = np.array([1.0, -1.0]) / (2 * h)
        assert w @ cov @ w == pytest.approx(Sigma[i, i], rel=1e-4)


def test_ascent_probability_matches_monte_carlo():
    gp, rng = make_gp(d=3)
    x = np.zeros(3)
    ascent = gp.ascent(x)
    post = gp.gradient_posterior(x)
    g = rng.multivariate_normal(post.mean, post.covariance, size=200_000)
    assert ascent.probability == pytest.approx(float(((g @ ascent.direction) > 0).mean()), abs=4e-3)
    q = post.mean @ np.linalg.solve(post.covariance, post.mean)
    assert ascent.probability == pytest.approx(0.5 * (1 + math.erf(math.sqrt(q / 2))), rel=1e-9)


def test_a_checkpointed_gp_predicts_bit_for_bit_with_its_saved_factors():
    from bps.errors import CheckpointError
    from tests.state_copy import through_checkpoint

    gp, rng = make_gp()
    state = through_checkpoint(gp.state_dict())
    copy = GradientGP.from_state_dict(state, gp.mean, 5)
    Z = 0.05 * rng.standard_normal((4, 5))
    for a, b in zip(gp.predict(Z), copy.predict(Z), strict=True):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(gp.gradient_posterior(Z[0]), copy.gradient_posterior(Z[0]), strict=True):
        np.testing.assert_array_equal(a, b)
    assert gp.ascent(Z[1]).probability == copy.ascent(Z[1]).probability
    with pytest.raises(CheckpointError, match=r"gp.L is a float64 array of shape \(12, 11\)"):
        GradientGP.from_state_dict({**state, "L": state["L"][:, 1:]}, gp.mean, 5)
    with pytest.raises(CheckpointError, match="lacks"):
        GradientGP.from_state_dict({k: v for k, v in state.items() if k != "alpha"}, gp.mean, 5)
