"""How high can the window R² of ABS's validation be? The R² of predictors that know J.

ABS scores its critics by the R² of their predictions of the window's measured returns y_i
(`critics/r2_aggregate`; issue 14's goal is a median ≥ 0.5). Even a perfect critic cannot
predict the noise in y_i, and on tasks with observation normalization the window's y_i were
measured under the normalizers of earlier iterations, while a critic (and the GP) sees every
window policy under today's. This script measures that ceiling on saved ABS checkpoints:

- fresh J(x_i): the mean of `--episodes` fresh episodes of each window policy under the
  checkpoint's (current) normalizer;
- "J known": R² of y against the fresh J(x_i) (a predictor that knows the true returns, up to
  the fresh mean's own noise); "corrected": with that noise (s_i²/F) taken out of the residual,
  an estimate of the R² of the exact J;
- "perfect Q": R² of y against Ĵ(θ) + J(x_i) − J(θ), which is what the advantage mean
  predicts with exact Q^{π_θ} (it is anchored at the window's measured center return Ĵ(θ)),
  also corrected for the fresh means' noise;
- "noise only": 1 − mean_i(s_i² / n_i) / var(y), with s_i the spread of x_i's fresh episodes
  and n_i the episodes behind y_i (the center's rollouts or 1): the R² left once only the
  return noise is unexplained (no normalizer change, no error in Ĵ(θ));
- where the window spans normalizer updates and the checkpoint keeps each datum's normalizer
  (`ABS.measured_normalizers`, from session 9): "J known, as played", the same with each x_i
  played under its own normalizer, and the critics' R² under `measured` (below);
- the checkpoint's own critics, unchanged: their aggregated R² as ABS scores them (softmax of
  R², by default) under `--abs.window-normalizer current` (and `measured`), and how far off
  in scale they are (`calibration`).

Every median printed at the end is over the checkpoints at iteration 3 or later.

    python benchmarks/r2_ceiling.py CKPT.zip ... [--episodes 10] [--out results/r2-ceiling.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np

from bps.critics.validation import (
    aggregated,
    critic_weights,
    held_out_r_squared,
    predict_advantages,
    r_squared,
)
from bps.envs.evaluator import EvalJob, Evaluator
from bps.policies.linear import LinearPolicy
from bps.run.checkpoint import read_checkpoint
from critic_quality import load, validated  # a checkpoint's ABS method; its center


def fresh_returns(m: Any, X: np.ndarray, normalizers: list, episodes: int,
                  rng: np.random.Generator, workers: int) -> np.ndarray:
    """`episodes` fresh returns of each x_i under normalizer i: `window x episodes`."""
    jobs = [EvalJob(LinearPolicy(x, n, m.spec.action_low, m.spec.action_high),
                    tuple(int(s) for s in rng.integers(2**31, size=episodes)), False)
            for x, n in zip(X, normalizers, strict=True)]
    with Evaluator(m.config.env, workers=workers) as ev:
        return np.array([[e.objective for e in g] for g in ev(jobs)])


def window_predictions(m: Any, X: np.ndarray, window: int, normalizers: list | None,
                       ensemble: Any = None) -> np.ndarray:
    """Each critic's prediction of the window's returns (`K x n`), as ABS._validate makes it,
    by the checkpoint's critics or by `ensemble` (anything with CriticEnsemble's `q_mean`)."""
    samples = m.validation_samples if m.config.abs.validation_states > 0 else m.samples
    center, policy = validated(m)  # not m.theta: the checkpoint has stepped past it
    adv = predict_advantages(m.ensemble if ensemble is None else ensemble, X,
                             samples[-window:], center, policy, normalizers)
    return m.center_return + adv.double().numpy()


def critic_r2(m: Any, y: np.ndarray, predictions: np.ndarray) -> float:
    """The aggregated R² of the checkpoint's critics on its window (as ABS._validate)."""
    w = critic_weights(y, predictions, m.center_return, m.aggregation)
    return float(r_squared(y, aggregated(w, predictions, m.center_return, m.aggregation)[None])[0])


def calibration(m: Any, y: np.ndarray, P: np.ndarray) -> dict[str, float]:
    """How far the checkpoint's softmax-aggregated critics (predictions `P`) are off in scale:
    the factor c ≥ 0 that best fits y − Ĵ(θ) ≈ c·(ŷ − Ĵ(θ)) on the window, the R² with it (in
    sample, and with c and the weights fitted without the point predicted), the correlation of
    ŷ with y, the flat mean's R² (c = 0) and the stacked weights' held-out R²."""
    c0, n = m.center_return, len(y)

    def fit(y: np.ndarray, P: np.ndarray) -> tuple[float, np.ndarray]:
        """(c, the softmax weights) fitted on the scores `y` and predictions `P`."""
        w = critic_weights(y, P, c0, "softmax")
        d = aggregated(w, P, c0, "softmax") - c0
        return max(0.0, float(d @ (y - c0)) / max(float(d @ d), 1e-300)), w

    c, w = fit(y, P)
    agg = aggregated(w, P, c0, "softmax")
    held = np.empty(n)
    for i in range(n):
        keep = np.arange(n) != i
        ci, wi = fit(y[keep], P[:, keep])
        held[i] = c0 + ci * (aggregated(wi, P[:, i : i + 1], c0, "softmax")[0] - c0)
    return {"critic_scale": c,
            "r2_scaled": float(r_squared(y, (c0 + c * (agg - c0))[None])[0]),
            "r2_scaled_held_out": float(r_squared(y, held[None])[0]),
            "r2_stacked_held_out": held_out_r_squared(y, P, c0, "stacked"),
            "r2_flat": float(r_squared(y, np.full((1, n), c0))[0]),
            "correlation": float(np.corrcoef(agg, y)[0, 1])}


def ceiling(m: Any, episodes: int, seed: int, workers: int) -> dict[str, Any]:
    window = m.config.bo.window
    X, y = np.stack(m.X[-window:]), np.array(m.y[-window:])
    is_center = np.array([s is not None for s in m.center_noise[-window:]])
    n = np.where(is_center, m.config.bo.center_rollouts, 1)
    center = int(np.flatnonzero(is_center)[-1])
    rng = np.random.default_rng(seed)
    returns = fresh_returns(m, X, [m.normalizer] * len(X), episodes, rng, workers)
    J, spread = returns.mean(1), returns.std(1, ddof=1)
    perfect_q = y[center] + J - J[center]
    predictions = window_predictions(m, X, len(y), None)
    noise_only = 1.0 - float(np.mean(spread**2 / n)) / float(y.var())
    row = {"task": m.config.task, "iteration": m.iteration, "window": len(y),
           "normalized": bool(m.config.env.normalize_observations),
           "r2_J_known": float(r_squared(y, J[None])[0]),
           # the fresh mean's own noise (s²/F per policy) removed from its residual:
           "r2_J_known_corrected": float(r_squared(y, J[None])[0])
           + float(np.mean(spread**2) / episodes / y.var()),
           "r2_perfect_q": float(r_squared(y, perfect_q[None])[0]),
           "r2_perfect_q_corrected": float(r_squared(y, perfect_q[None])[0])
           + float((np.mean(spread**2) + spread[center] ** 2) / episodes / y.var()),
           "r2_noise_only": noise_only,
           "y_std": float(y.std()), "noise_std_median": float(np.median(spread)),
           "center_offset": float(y[center] - J[center]),
           "r2_critics_current": critic_r2(m, y, predictions), **calibration(m, y, predictions)}
    measured = getattr(m, "measured_normalizers", [])[-window:]
    if len(measured) == len(y) and any(n.n != m.normalizer.n for n in measured):
        row["r2_critics_measured"] = critic_r2(m, y, window_predictions(m, X, len(y), measured))
        played = fresh_returns(m, X, measured, episodes, rng, workers)
        r2 = float(r_squared(y, played.mean(1)[None])[0])
        row["r2_J_known_as_played"] = r2
        # as "corrected" above: the fresh means' own noise taken out of the residual
        row["r2_J_known_as_played_corrected"] = r2 + float(
            np.mean(played.var(1, ddof=1)) / episodes / y.var())
    return row


def run_episodes(path: Path) -> int:
    """The learning episodes the run had played when it wrote the checkpoint `path`."""
    return int(read_checkpoint(path).state["episodes"])


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoints", type=Path, nargs="+")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--workers", type=int, default=1)
    p.add_argument("--out", type=Path, default=None)
    args = p.parse_args()
    rows = []
    print("| checkpoint | task | iteration | episodes | J known | corrected | perfect Q "
          "| J known, as played | corrected | noise only | std(y) | median episode spread "
          "| critics: current | critics: measured |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for path in args.checkpoints:
        r = {"checkpoint": str(path), "episodes": run_episodes(path),
             **ceiling(load(path), args.episodes, args.seed, args.workers)}
        rows.append(r)
        f = lambda key, r=r: f"{r[key]:.3f}" if key in r else "–"  # noqa: E731
        print(f"| {path.parent.name}/{path.name} | {r['task']} | {r['iteration']} | "
              f"{r['episodes']} | "
              f"{f('r2_J_known')} | {f('r2_J_known_corrected')} | {f('r2_perfect_q')} | "
              f"{f('r2_J_known_as_played')} | {f('r2_J_known_as_played_corrected')} | "
              f"{f('r2_noise_only')} | {r['y_std']:.4f} | {r['noise_std_median']:.4f} | "
              f"{f('r2_critics_current')} | {f('r2_critics_measured')} |", flush=True)
    for key in ("r2_J_known", "r2_J_known_corrected", "r2_perfect_q", "r2_perfect_q_corrected",
                "r2_J_known_as_played", "r2_J_known_as_played_corrected",
                "r2_noise_only", "r2_critics_current", "r2_critics_measured", "critic_scale",
                "r2_scaled", "r2_scaled_held_out", "r2_stacked_held_out", "r2_flat", "correlation"):
        values = [r[key] for r in rows if key in r and r["iteration"] >= 3]
        if values:
            print(f"median {key} over iterations ≥ 3: {np.median(values):.3f} ({len(values)})")
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
