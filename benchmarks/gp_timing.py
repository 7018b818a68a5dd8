"""GP fit (32-start L-BFGS-B) and MPD acquisition (32 starts) time against d and n.

    python benchmarks/gp_timing.py

Data: n points around θ = 0 with σ = 0.025 offsets and a smooth synthetic return, the
lengthscale box of Hopper. Each cell is the median of 3 repetitions.
"""

from __future__ import annotations

import time

import numpy as np

from bps.acquisition import MPDAcquisition, maximize_in_box
from bps.gp import ConstantMean, GradientGP
from bps.gp.model import FitOptions

SIZES = [(4, 21), (16, 39), (33, 51), (102, 63), (216, 75)]


def main() -> None:
    print("| d | n | GP fit (s) | acquisition (s) |")
    print("|---|---|---|---|")
    for d, n in SIZES:
        fits, acqs = [], []
        for rep in range(3):
            rng = np.random.default_rng(rep)
            X = 0.025 * rng.standard_normal((n, d))
            y = np.sin(20 * X).sum(-1) / np.sqrt(d) * 0.1 + 0.01 * rng.standard_normal(n)
            start = time.perf_counter()
            gp = GradientGP.fit(X, y, ConstantMean(), FitOptions((0.00125, 0.025), 0.01, 32), rng)
            fits.append(time.perf_counter() - start)
            start = time.perf_counter()
            maximize_in_box(MPDAcquisition(gp, np.zeros(d)), np.zeros(d), 0.1, 0.025, 32, rng)
            acqs.append(time.perf_counter() - start)
        print(f"| {d} | {n} | {np.median(fits):.3f} | {np.median(acqs):.3f} |")


if __name__ == "__main__":
    main()
