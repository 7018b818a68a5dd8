"""GP fit: 32 random starts (the paper) against fewer starts plus a warm start from the
previous fit's optimum, on the real windows of a short run.

    python benchmarks/gp_fit_starts.py --method abs --task hopper --episodes 110

Records every fit's (X, y − m(X), box) of the run, then refits each window with each strategy
(warm starts chain through the windows, as in a run) and reports the time per fit and the gap of
the best negative log marginal likelihood to the 32-start fit.
"""

from __future__ import annotations

import argparse
import time
from functools import partial

import numpy as np

import bps.gp.model as gp_model
from bps.gp.fit import FIT_FTOL
from bps.gp.fit import negative_log_likelihood_batch as nll_of
from bps.optim import Pruning, minimize_multistart
from recording import record_calls

STRATEGIES = [("32 random (paper)", 32, False, None), ("16 + warm", 15, True, None),
              ("8 + warm", 7, True, None), ("4 + warm", 3, True, None),
              ("warm only", 0, True, None), ("8 random", 8, False, None),
              ("32 + warm, 4 go on after 10 rounds", 31, True, Pruning(10, 4)),
              ("32 + warm, 2 go on after 5 rounds", 31, True, Pruning(5, 2)),
              ("16 + warm, 2 go on after 10 rounds", 15, True, Pruning(10, 2))]


def record_windows(method: str, task: str, episodes: int) -> list[tuple]:
    """Every GP fit's (X, y − m(X), box) of a run."""
    return record_calls(gp_model, "fit_hyperparameters",
                        lambda X, residual, bounds, *_, **__: (X.copy(), residual.copy(), bounds),
                        method, task, episodes)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--method", default="abs")
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--episodes", type=int, default=110)
    args = parser.parse_args()
    windows = record_windows(args.method, args.task, args.episodes)
    times = np.zeros((len(windows), len(STRATEGIES)))
    nll = np.zeros_like(times)
    previous: dict[str, np.ndarray] = {}
    for i, (X, residual, bounds) in enumerate(windows):
        lo, hi = bounds.packed(X.shape[1])
        starts = lo + np.random.default_rng(i).random((32, len(lo))) * (hi - lo)
        for j, (name, k, warm, pruning) in enumerate(STRATEGIES):
            s = starts[:k]
            if warm and name in previous:
                s = np.vstack([np.clip(previous[name], lo, hi), s])
            if not len(s):  # "warm only" on the first window: one random start
                s = starts[:1]
            t = time.perf_counter()
            result = minimize_multistart(partial(nll_of, X=X, residual=residual), s, lo, hi,
                                         ftol=FIT_FTOL, pruning=pruning)
            times[i, j], nll[i, j] = time.perf_counter() - t, result.value
            previous[name] = result.x
    print(f"{len(windows)} fits of `{args.method} {args.task}` ({args.episodes} episodes), "
          f"d = {windows[0][0].shape[1]}, n ≤ {max(w[0].shape[0] for w in windows)}\n")
    print("| starts | median s / fit | NLL gap to 32 starts: median | 90% | max | share > 0.1 |")
    print("|---|---|---|---|---|---|")
    for j, (name, *_) in enumerate(STRATEGIES):
        gap = nll[:, j] - nll[:, 0]
        print(f"| {name} | {np.median(times[:, j]):.3f} | {np.median(gap):.3f} | "
              f"{np.quantile(gap, 0.9):.3f} | {gap.max():.3f} | {(gap > 0.1).mean():.2f} |")


if __name__ == "__main__":
    main()
