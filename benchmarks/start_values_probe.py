"""Would the critics' values at each episode's start state take the start noise out of R²?

For deterministic dynamics and exact Q^{π_θ}, one episode of x from s₀ telescopes:
    G(x; s₀) = V^θ(s₀) + Σ_t γ^t [Q^θ(s_t, π_x(s_t)) − V^θ(s_t)]   (+ γ^T V^θ(s_T) at truncation)
so predicting a window policy on its own episode with V_k(s₀) − V_k(center's starts) in place of
the constant Ĵ(θ) would predict its *measured* return, start noise included. This probe reads a
finished Swimmer run's checkpoint (its episodes are all 1,000 steps, so they are found in the
replay buffer by position, counted from metrics.jsonl) and scores, on the final window with every
state of every episode:
- "anchored": Ĵ(θ) + A_k (the paper's prediction, exact sums);
- "start-corrected": Ĵ(θ) + (V_k(s₀,i) − V_k(s₀,center)) + A_k;
- "start values alone": the correction without the advantages.

    python benchmarks/start_values_probe.py benchmarks/out/acc16/abs-v4-swimmer-s1
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import torch

from bps.critics.state_sample import StateSample
from bps.critics.validation import (
    aggregated,
    fitted_aggregate,
    held_out_r_squared,
    predict_advantages,
    r_squared,
)
from bps.run.checkpoint import load_checkpoint
from bps.run.records import read_metrics
from critic_quality import validated  # the center a checkpoint's critics were scored for

STEPS = 1000  # Swimmer's episodes never terminate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run", type=Path, help="a finished Swimmer ABS run folder")
    folder = parser.parse_args().run
    m = load_checkpoint(folder).method
    buffer, gamma = m.buffer, m.config.env.gamma
    assert buffer.size % STEPS == 0, "every episode must have 1,000 steps (Swimmer)"
    observations = buffer._arrays.obs[: buffer.size].double().numpy()
    counts, previous = [], 0  # episodes per datum, in order: the center (E) then its queries
    for row in read_metrics(folder):
        played, previous = row["episodes"] - previous, row["episodes"]
        counts += [m.config.bo.center_rollouts] + [1] * (played - m.config.bo.center_rollouts)
    assert sum(counts) * STEPS == buffer.size and len(counts) == m.next_serial
    first = np.cumsum([0] + counts[:-1])
    window = list(range(len(counts)))[-m.config.bo.window:]
    X, y = np.stack(m.X[-len(window):]), np.array(m.y[-len(window):])
    theta, policy = validated(m)  # not m.theta: the checkpoint has stepped past it
    ensemble = m.ensemble
    samples, starts = [], []
    for j in window:
        episodes = [observations[(first[j] + e) * STEPS:(first[j] + e + 1) * STEPS]
                    for e in range(counts[j])]
        samples.append(StateSample(np.concatenate(episodes),
                                   np.tile(gamma ** np.arange(STEPS), counts[j]) / counts[j]))
        starts.append(np.stack([e[0] for e in episodes]))
    A = predict_advantages(ensemble, X, samples, theta, policy).double().numpy()
    center = torch.as_tensor(theta, dtype=ensemble.dtype)
    with torch.no_grad():
        V = np.stack([ensemble.q_mean(o := policy.normalize(s), policy.actions(center, o))
                      .double().numpy().mean(-1) for s in starts], 1)  # K x n
    at_center = [i for i, j in enumerate(window) if counts[j] > 1][-1]
    C, J = V - V[:, at_center : at_center + 1], m.center_return
    print("| prediction | per-critic R² | corr with y, per critic | stacked + offset | held out |")
    print("|---|---|---|---|---|")
    for name, P in (("anchored", J + A), ("start-corrected", J + C + A), ("start values alone", J + C)):
        w, b = fitted_aggregate(y, P, J, "stacked", True)
        fit = r_squared(y, aggregated(w, P, J, "stacked", b)[None])[0]
        corr = ", ".join(f"{np.corrcoef(p, y)[0, 1]:.2f}" for p in P)
        print(f"| {name} | {', '.join(f'{r:.2f}' for r in r_squared(y, P))} | {corr} | {fit:.3f} | "
              f"{held_out_r_squared(y, P, J, 'stacked', True):.3f} |")
    print(f"std(y) {y.std():.4f}; std of the critics' mean start correction {C.mean(0).std():.4f}")


if __name__ == "__main__":
    main()
