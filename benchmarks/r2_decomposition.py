"""Where the window R² of ABS's critics is lost: a decomposition along each policy's own episodes.

ABS validates critic k by predicting each window policy's measured score y_i on that policy's
own visited states (ALGORITHM §6): ŷ_i = Ĵ(θ) + Σ_t ω_t [Q_k(s_t, π_i(s_t)) − V_k(s_t)], with
V_k(s) = Q_k(s, π_θ(s)) and ω_t = γ^t/E over x_i's E episodes. On an episode of x_i itself the
action π_i(s_t) is the one played, a_t, so with the critic's Bellman residual on that transition

    ε_t = Q_k(s_t, a_t) − r_t/scale − γ(1 − terminated_t) V_k(s_{t+1})

the sum telescopes (for every k, exactly):

    ŷ_i − Ĵ(θ) = G_i − V_k(s_0) + γ^T (1 − terminated) V_k(s_T) + Σ_t γ^t ε_t,

G_i = Σ_t γ^t r_t/scale being x_i's measured score y_i. So

    y_i − ŷ_i = [V_k(s_0) − Ĵ(θ)]  −  γ^T V_k(s_T)  −  Σ_t γ^t ε_t,
                 the anchor          the tail        the Bellman residuals along the episode.

A critic that is Bellman-consistent along the window's own transitions scores near 1 whatever
the return noise, since y_i's noise cancels. This script measures, on saved checkpoints, how
large each part is, and the R² the critics would reach with each part removed:

- `as run`: the checkpoint's critics on its stored state samples (`--abs.max-states` states per
  episode, drawn ∝ γ^t), i.e. the logged critics/r2_k, and with all of the episode's states;
- `residuals off`: ŷ with Σ γ^t ε_t set to 0 (a Bellman-consistent critic with the same V_k);
- each of them also with the critic's own best constant added (`own offset`: what a fitted
  offset removes, the mean of the anchor among it), and aggregated with the run's weights as
  it aggregates (`--abs.aggregation`) and with `--abs.mean-offset fitted` (`fitted offset`).

Each window policy's full episodes are found in the replay buffer by its sampled states. Medians
over the checkpoints given (all of them; pass the ones at iteration ≥ 3). Beside them, the median
critic R² and the stacked held-out R² against the stepped `m.theta`, as the checkpoint probes
before session 21 scored the critics (`critic_quality.validated` says why that was wrong).

    python benchmarks/r2_decomposition.py CKPT.zip ... [--out results/r2-decomposition.json]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bps.critics.validation import (
    aggregated,
    fitted_aggregate,
    held_out_r_squared,
    predict_advantages,
    r_squared,
)
from critic_quality import load, validated  # a checkpoint's ABS method; its center


def episode_bounds(buffer: Any) -> list[tuple[int, int]]:
    """The buffer's rows cut into episodes, [start, stop) each: a row whose s differs from the
    previous row's s′ starts one, so within an episode s′_t is exactly s_{t+1}."""
    assert buffer.size < buffer.capacity, "the buffer wrapped around: episodes cannot be recovered"
    obs = buffer._arrays.obs[: buffer.size].numpy()
    nxt = buffer._arrays.next_obs[: buffer.size].numpy()
    starts = np.flatnonzero(np.r_[True, np.any(obs[1:] != nxt[:-1], axis=1)])
    return list(zip(starts, np.r_[starts[1:], buffer.size], strict=True))


def episodes_of(m: Any) -> tuple[dict[bytes, int], list[tuple[int, int]]]:
    """`episode_bounds`, and a map from an observation row's bytes to its episode."""
    bounds = episode_bounds(m.buffer)
    obs = m.buffer._arrays.obs[: m.buffer.size].numpy()
    owner = np.repeat(np.arange(len(bounds)), [b - a for a, b in bounds])
    return {row.tobytes(): int(e) for row, e in zip(obs, owner, strict=True)}, bounds


def own_episodes(index: dict[bytes, int], sample: Any) -> list[int]:
    """The episodes (`episodes_of`'s numbers) that a window datum's sampled states came from."""
    return sorted({index[np.asarray(s, np.float32).tobytes()] for s in sample.states})


def decompose(m: Any) -> dict[str, Any]:
    window, env = m.config.bo.window, m.config.env
    X, y = np.stack(m.X[-window:]), np.array(m.y[-window:])
    samples = m.samples[-window:]
    normalizers = m.measured_normalizers[-window:]
    index, bounds = episodes_of(m)
    center, policy = validated(m)
    ens, dtype = m.ensemble, m.ensemble.dtype
    arrays = m.buffer._arrays
    theta = torch.as_tensor(center, dtype=dtype)
    K, n = ens.critics, len(y)
    parts = {name: np.zeros((K, n)) for name in ("all", "G", "v0", "tail", "residual")}
    action_gap = 0.0
    for i, (sample, normalizer) in enumerate(zip(samples, normalizers, strict=True)):
        own = own_episodes(index, sample)
        for e in own:
            a, b = bounds[e]
            s_raw = arrays.obs[a:b].double().numpy()
            s = policy.normalize(s_raw)
            # s_0 … s_T: the episode's states and its last s′ (every other s′_t is s_{t+1})
            s_path = policy.normalize(np.concatenate(
                [s_raw, arrays.next_obs[b - 1 : b].double().numpy()]))
            own_obs = torch.as_tensor(normalizer(s_raw), dtype=dtype)
            played = arrays.actions[a:b].to(dtype)
            pi_x = policy.actions_own(torch.as_tensor(X[i], dtype=dtype).expand(b - a, -1), own_obs)
            action_gap = max(action_gap, float((pi_x - played).abs().max()))
            discount = env.gamma ** np.arange(b - a) / len(own)
            with torch.no_grad():
                v_path = ens.q_mean(s_path, policy.actions(theta, s_path)).double().numpy()
                v, v_next = v_path[:, :-1], v_path[:, 1:]
                q_played = ens.q_mean(s, played).double().numpy()
                q_own = ens.q_mean(s, pi_x).double().numpy()
            r = arrays.rewards[a:b].double().numpy() / env.reward_scale
            done = arrays.terminated[a:b].double().numpy()
            eps = q_played - r - env.gamma * (1 - done) * v_next
            parts["all"][:, i] += (q_own - v) @ discount
            parts["G"][:, i] += r @ discount
            parts["v0"][:, i] += v[:, 0] / len(own)
            parts["tail"][:, i] += env.gamma * discount[-1] * (1 - done[-1]) * v_next[:, -1]
            parts["residual"][:, i] += eps @ discount
    J = m.center_return
    _, sampled = m.window_scores()  # as the run scored them (under --abs.window-normalizer)
    every = J + parts["all"]
    identity = every - (J + parts["G"] - parts["v0"] + parts["tail"] + parts["residual"])
    anchor = parts["v0"] - J
    consistent = J + parts["G"] - parts["v0"] + parts["tail"]
    total = float(((y - y.mean()) ** 2).sum())

    def aggregate(P: np.ndarray, fit_offset: bool) -> float:  # the run's weights (and offset)
        w, b = fitted_aggregate(y, P, J, m.aggregation, fit_offset)
        return float(r_squared(y, aggregated(w, P, J, m.aggregation, b)[None])[0])

    def spread(v: np.ndarray) -> list[float]:  # each critic's Σ(v − v̄)² in units of Σ(y − ȳ)²
        return (((v - v.mean(1, keepdims=True)) ** 2).sum(1) / total).tolist()

    # what the probes before session 21 scored: the same critics against the stepped m.theta
    stepped = J + predict_advantages(ens, X, samples, m.theta, m.policy_form()).double().numpy()
    variants = {"as run": sampled, "all states": every, "residuals off": consistent}
    offset = {f"{k}, own offset": P + (y - P).mean(1, keepdims=True) for k, P in variants.items()}
    r2_median = {k: float(np.median(r_squared(y, P))) for k, P in (variants | offset).items()}
    # the checkpoint was written after the step, which counted the next iteration in
    return {"iteration": int(m.iteration) - 1, "n": n, "std_y": float(y.std()),
            "G_minus_y": float(np.abs(parts["G"][0] - y).max()),
            "identity_error": float(np.abs(identity).max()), "action_gap": action_gap,
            "r2_median": r2_median,
            "r2_aggregate": {k: aggregate(P, False) for k, P in variants.items()}
            | {f"{k}, fitted offset": aggregate(P, True) for k, P in variants.items()},
            "stepped_center": {"r2_median": float(np.median(r_squared(y, stepped))),
                               "stacked_held_out": held_out_r_squared(y, stepped, J, "stacked")},
            "validated_center": {"r2_median": r2_median["as run"],
                                 "stacked_held_out": held_out_r_squared(y, sampled, J, "stacked")},
            "anchor_mean": anchor.mean(1).tolist(),
            "spread": {"anchor": spread(anchor), "tail": spread(parts["tail"]),
                       "residual": spread(parts["residual"])}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    rows = []
    for path in args.checkpoints:
        row = {"checkpoint": str(path), **decompose(load(path))}
        rows.append(row)
        print(f"{path} (iteration {row['iteration']}): identity {row['identity_error']:.1e}, "
              f"|π_x(s) − a| ≤ {row['action_gap']:.1e}, |G − y| ≤ {row['G_minus_y']:.1e}")
        print("  median critic R²: " + ", ".join(f"{k} {v:+.3f}" for k, v in row["r2_median"].items()))
        print("  aggregate R²:     " + ", ".join(f"{k} {v:+.3f}" for k, v in row["r2_aggregate"].items()))
        print("  spread / Σ(y − ȳ)², median over critics: " + ", ".join(
            f"{k} {np.median(v):.2f}" for k, v in row["spread"].items()))
    if len(rows) > 1:
        print(f"\nMedians over {len(rows)} checkpoints:")
        for key in ("r2_median", "r2_aggregate", "stepped_center", "validated_center"):
            print(f"  {key}: " + ", ".join(
                f"{k} {np.median([r[key][k] for r in rows]):+.3f}" for k in rows[0][key]))
        print("  spread: " + ", ".join(
            f"{k} {np.median([np.median(r['spread'][k]) for r in rows]):.2f}"
            for k in rows[0]["spread"]))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
