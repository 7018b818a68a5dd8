"""How high can the window R² of ABS's validation be? The R² of predictors that know J.

ABS scores its critics by the R² of their predictions of the window's measured returns y_i
(`critics/r2_aggregate`; issue 14's goal is a median ≥ 0.5). Even a perfect critic cannot
predict the noise in y_i, and on tasks with observation normalization the window's y_i were
measured under the normalizers of earlier iterations, while a critic (and the GP) sees every
window policy under today's. This script measures that ceiling on saved ABS checkpoints:

- fresh J(x_i): the mean of `--episodes` fresh episodes of each window policy under the
  checkpoint's (current) normalizer;
- "J known": R² of y against the fresh J(x_i) (a predictor that knows the true returns, up to
  the fresh mean's own noise);
- "perfect Q": R² of y against Ĵ(θ) + J(x_i) − J(θ), which is what the advantage mean
  predicts with exact Q^{π_θ} (it is anchored at the window's measured center return Ĵ(θ));
- "noise only": 1 − mean_i(s_i² / n_i) / var(y), with s_i the spread of x_i's fresh episodes
  and n_i the episodes behind y_i (the center's rollouts or 1): the R² left once only the
  return noise is unexplained (no normalizer change, no error in Ĵ(θ)).

    python benchmarks/r2_ceiling.py CKPT.pkl ... [--episodes 10] [--out results/r2-ceiling.json]
"""

from __future__ import annotations

import argparse
import json
import pickle
from pathlib import Path
from typing import Any

import numpy as np

from bps.critics.validation import r_squared
from bps.envs.evaluator import EvalJob, Evaluator
from bps.policies.linear import LinearPolicy


def load(path: Path) -> Any:
    with path.open("rb") as f:
        return pickle.load(f)["state"].method


def ceiling(m: Any, episodes: int, seed: int, workers: int) -> dict[str, Any]:
    window = m.config.bo.window
    X, y = np.stack(m.X[-window:]), np.array(m.y[-window:])
    is_center = np.array([s is not None for s in m.center_noise[-window:]])
    n = np.where(is_center, m.config.bo.center_rollouts, 1)
    center = int(np.flatnonzero(is_center)[-1])
    rng = np.random.default_rng(seed)
    jobs = [EvalJob(LinearPolicy(x, m.normalizer, m.spec.action_low, m.spec.action_high),
                    tuple(int(s) for s in rng.integers(2**31, size=episodes)), False) for x in X]
    with Evaluator(m.config.env, workers=workers) as ev:
        groups = ev(jobs)
    returns = np.array([[e.objective for e in g] for g in groups])  # window x episodes
    J, spread = returns.mean(1), returns.std(1, ddof=1)
    perfect_q = y[center] + J - J[center]
    noise_only = 1.0 - float(np.mean(spread**2 / n)) / float(y.var())
    return {"task": m.config.task, "iteration": m.iteration, "window": len(y),
            "normalized": bool(m.config.env.normalize_observations),
            "r2_J_known": float(r_squared(y, J[None])[0]),
            "r2_perfect_q": float(r_squared(y, perfect_q[None])[0]),
            "r2_noise_only": noise_only,
            "y_std": float(y.std()), "noise_std_median": float(np.median(spread)),
            "center_offset": float(y[center] - J[center])}


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoints", type=Path, nargs="+")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    rows = []
    print("| checkpoint | task | iteration | J known | perfect Q | noise only | std(y) "
          "| median episode spread | Ĵ(θ) − J(θ) |")
    print("|---|---|---|---|---|---|---|---|---|")
    for path in args.checkpoints:
        r = {"checkpoint": str(path), **ceiling(load(path), args.episodes, args.seed,
                                                args.workers)}
        rows.append(r)
        print(f"| {path.parent.name}/{path.name} | {r['task']} | {r['iteration']} | "
              f"{r['r2_J_known']:.3f} | {r['r2_perfect_q']:.3f} | {r['r2_noise_only']:.3f} | "
              f"{r['y_std']:.4f} | {r['noise_std_median']:.4f} | {r['center_offset']:+.4f} |",
              flush=True)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
