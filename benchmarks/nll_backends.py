"""One batched marginal-likelihood call (value and gradient for 32 starts): the numpy code in
`bps.gp.fit` against a fully batched torch candidate (float64, 1 thread), same inputs.

    python benchmarks/nll_backends.py

The torch version is not used by BPS: it is a measured lead for a faster GP fit. It checks its
agreement with the numpy values and gradients before timing. Each time is the mean of 100
calls; the two versions alternate twice so that a change in machine load shows.
"""

from __future__ import annotations

import math
import time

import numpy as np
import torch
from threadpoolctl import threadpool_limits

from bps.gp.fit import HyperparameterBounds, negative_log_likelihood_batch

SIZES = [(4, 21), (33, 51), (102, 75), (216, 75)]


def nll_torch(P: np.ndarray, X: np.ndarray, residual: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The same NLL and gradient as `negative_log_likelihood_batch`, every start in one batch
    (no failed-row handling: a candidate, not a replacement)."""
    n, d = X.shape
    p, x, res = torch.from_numpy(P), torch.from_numpy(X - X.mean(0)), torch.from_numpy(residual)
    lam = torch.exp(-2 * p[:, :d]) / d
    sf2, sn2, c = torch.exp(2 * p[:, -3]), torch.exp(2 * p[:, -2]), p[:, -1]
    a = x * lam.sqrt()[:, None, :]
    a2 = (a * a).sum(-1)
    k_f = sf2[:, None, None] * torch.exp(
        -0.5 * (a2[:, :, None] + a2[:, None, :] - 2.0 * a @ a.transpose(1, 2)).clamp_min(0.0))
    L, _ = torch.linalg.cholesky_ex(k_f + sn2[:, None, None] * torch.eye(n, dtype=k_f.dtype))
    k_inv = torch.cholesky_inverse(L)
    r = res[None, :] - c[:, None]
    alpha = (k_inv @ r[:, :, None])[..., 0]
    values = (0.5 * (r * alpha).sum(1) + torch.log(torch.diagonal(L, dim1=1, dim2=2)).sum(1)
              + 0.5 * n * math.log(2 * math.pi))
    W = k_inv - alpha[:, :, None] * alpha[:, None, :]
    M = W * k_f
    grad_l = (M.sum(2) @ (x * x) - (x[None] * (M @ x)).sum(1)) * lam
    grads = torch.cat([grad_l, M.sum((1, 2))[:, None],
                       (sn2 * torch.diagonal(W, dim1=1, dim2=2).sum(1))[:, None],
                       -alpha.sum(1)[:, None]], 1)
    return values.numpy(), grads.numpy()


def main() -> None:
    torch.set_num_threads(1)
    print("| d | n | numpy (ms, 2 passes) | torch (ms, 2 passes) | torch speed-up |")
    print("|---|---|---|---|---|")
    rng = np.random.default_rng(0)
    for d, n in SIZES:
        X, y = 0.02 * rng.standard_normal((n, d)), 0.1 * rng.standard_normal(n)
        lo, hi = HyperparameterBounds.from_data((0.00125, 0.025), 0.1, 0.02, False,
                                                1e-4).packed(d)
        P = lo + rng.random((32, d + 3)) * (hi - lo)
        with threadpool_limits(limits=1, user_api="blas"):
            (v0, g0), (v1, g1) = negative_log_likelihood_batch(P, X, y), nll_torch(P, X, y)
            np.testing.assert_allclose(v1, v0, rtol=1e-10)
            np.testing.assert_allclose(g1, g0, rtol=1e-8, atol=1e-10 * np.abs(g0).max())
            times = []
            for f in (negative_log_likelihood_batch, nll_torch) * 2:
                start = time.perf_counter()
                for _ in range(100):
                    f(P, X, y)
                times.append((time.perf_counter() - start) * 10)
        print(f"| {d} | {n} | {times[0]:.2f}, {times[2]:.2f} | {times[1]:.2f}, {times[3]:.2f} "
              f"| {(times[0] + times[2]) / (times[1] + times[3]):.2f}× |")


if __name__ == "__main__":
    main()
