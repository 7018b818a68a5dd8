"""The ARD RBF kernel's three forms (the GP's, the fits' batch, the acquisitions' differences)
against the definition written out, and the batch against its rows."""

import math

import numpy as np

from bps.gp.kernel import (
    inverse_squared_lengthscales,
    rbf,
    rbf_from_squared_distance,
    rbf_scaled,
)


def points(n, d, rng, offset=0.5):
    return offset + 0.03 * rng.standard_normal((n, d))  # away from the origin on purpose


def definition(x, z, lengthscale, outputscale):
    """k(x, z) = σ_f² exp(−½ Σ_j (x_j − z_j)² / (ℓ_j² d)), one pair at a time."""
    d = len(x)
    r2 = sum((a - b) ** 2 / (ell**2 * d) for a, b, ell in zip(x, z, lengthscale, strict=True))
    return outputscale**2 * math.exp(-0.5 * r2)


def test_rbf_is_the_definition():
    rng = np.random.default_rng(0)
    X1, X2 = points(7, 5, rng), points(4, 5, rng)
    lengthscale, outputscale = 0.01 + 0.04 * rng.random(5), 0.7
    K = rbf(X1, X2, lengthscale, outputscale)
    expected = [[definition(x, z, lengthscale, outputscale) for z in X2] for x in X1]
    np.testing.assert_allclose(K, expected, rtol=1e-10, atol=0)


def test_a_batch_of_scaled_kernels_is_each_row_alone_bit_for_bit_and_the_gp_kernel():
    rng = np.random.default_rng(1)
    n, d, q = 9, 6, 5
    X = points(n, d, rng)
    X = X - X.mean(axis=0)
    lengthscales = 0.01 + 0.04 * rng.random((q, d))
    outputscales = 0.2 + rng.random(q)
    w = np.sqrt(inverse_squared_lengthscales(lengthscales))[:, None, :]
    A = X * w
    variances = np.array([s**2 for s in outputscales.tolist()])
    K = rbf_scaled(A, A.copy(), variances[:, None, None])
    assert K.shape == (q, n, n)
    for i in range(q):
        np.testing.assert_array_equal(K[i], rbf_scaled(A[i], A[i].copy(), variances[i]))
        np.testing.assert_allclose(K[i], rbf(X, X, lengthscales[i], float(outputscales[i])),
                                   rtol=1e-12, atol=0)


def test_the_difference_form_is_the_kernel_and_a_rounded_negative_distance_counts_as_zero():
    rng = np.random.default_rng(2)
    X, Z = points(8, 4, rng), points(3, 4, rng)
    lengthscale, outputscale = 0.01 + 0.04 * rng.random(4), 1.3
    D = (X[None, :, :] - Z[:, None, :]) * np.sqrt(inverse_squared_lengthscales(lengthscale))
    k = rbf_from_squared_distance((D * D).sum(-1), outputscale**2)  # q x n, as the acquisitions
    np.testing.assert_allclose(k, rbf(Z, X, lengthscale, outputscale), rtol=1e-12, atol=0)
    assert rbf_from_squared_distance(np.array([-0.5]), 2.0)[0] == 2.0
