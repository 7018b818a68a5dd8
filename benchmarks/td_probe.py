"""More critic training on a checkpoint, scored by where its window R² is lost (r2_decomposition).

A probe for issue 14: does more TD, or a λ-return target, make the critics Bellman-consistent
along the window's own episodes, which is what the paper's validation R² rewards
(r2_decomposition.py)? From each checkpoint's critics it trains a copy for the center they were
validated for, with one of the schedules below, then takes the window R² apart again.

- `td`: one-step TD as ABS trains (twin rule, Polyak τ every `every` steps, Adam); with τ = 1
  the target networks are hard copies every `every` steps, rounds of fitted-Q evaluation;
- `lambda`: the target of each replay row is Q̄(s_t, a_t) + Σ_j (γλ)^j δ_{t+j} along its episode,
  δ_k = r_k/scale + γ(1 − terminated_k) V̄(s_{k+1}) − Q̄(s_k, a_k), from the target networks,
  recomputed for the whole buffer every `refresh` steps. The sum corrects the played actions by
  the critic's own advantages (Q(λ) with off-policy corrections, Harutyunyan et al. 2016), so
  with exact Q^{π_θ} every δ is 0 in a deterministic simulator and the target is Q^{π_θ} itself,
  for any λ. λ = 0 is one-step TD.

Not an ABS option: a probe, with its seconds (the refresh of every row is its main cost).

    python benchmarks/td_probe.py CKPT.pkl ... [--out results/td-probe.json]
"""

from __future__ import annotations

import argparse
import copy
import json
import time
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import torch
from scipy.signal import lfilter

from bps.critics.targets import TDBatch
from critic_quality import load, validated  # a checkpoint's ABS method; its center
from r2_decomposition import decompose, episode_bounds


class Schedule(NamedTuple):
    steps: int
    batch: int
    lam: float = 0.0  # 0: one-step TD
    refresh: int = 250
    tau: float = 0.005
    every: int = 2
    lr: float = 3e-4
    twin: str = "min"


SCHEDULES = {
    "td 440x64 (abs's Swimmer iteration)": Schedule(440, 64),
    "td 2000x256": Schedule(2000, 256),
    "lambda 0.97, 2000x256": Schedule(2000, 256, lam=0.97),
    "fqe: hard sync every 250, 2000x256": Schedule(2000, 256, tau=1.0, every=250),
}


def lambda_targets(ens: Any, m: Any, policy: Any, theta: torch.Tensor, lam: float, twin: str,
                   episodes: list[tuple[int, int]]) -> torch.Tensor:
    """Q̄(s_t, a_t) + Σ_j (γλ)^j δ_{t+j} for every buffer row, per critic (`K x n`), along the
    buffer's `episodes` (`episode_bounds`)."""
    buf, env = m.buffer, m.config.env
    n, a = buf.size, buf._arrays
    view = buf.normalized(policy.normalizer, ens.dtype)
    with torch.no_grad():
        q = ens.q_mean(view.obs[:n], a.actions[:n].to(ens.dtype)).double().numpy()
        nxt = view.next_obs[:n]
        x = torch.cat([nxt, policy.actions(theta, nxt)], -1)
        heads = torch.cat([ens.target(x[i:i + 8192].expand(2 * ens.critics, -1, -1))
                           for i in range(0, n, 8192)], -1).reshape(ens.critics, 2, n)
        v = (heads.min(1).values if twin == "min" else heads.mean(1)).double().numpy()
    r = a.rewards[:n].double().numpy() / env.reward_scale
    delta = r + env.gamma * (1 - a.terminated[:n].double().numpy()) * v - q
    correction = np.zeros_like(delta)
    for start, stop in episodes:  # Σ_j (γλ)^j δ_{t+j} backwards along each episode
        correction[:, start:stop] = lfilter([1.0], [1.0, -env.gamma * lam],
                                            delta[:, start:stop][:, ::-1], axis=1)[:, ::-1]
    return torch.as_tensor(q + correction, dtype=ens.dtype)


def train(m: Any, s: Schedule, seed: int) -> tuple[Any, float]:
    """A copy of the checkpoint's critics after `s.steps` steps for its validated center."""
    ens = copy.deepcopy(m.ensemble)
    ens.sampler.manual_seed(seed)
    ens.generator.manual_seed(seed + 7)
    ens.lr = s.lr
    ens.reset_optimizer()
    center, policy = validated(m)
    theta, env, K = torch.as_tensor(center, dtype=ens.dtype), m.config.env, ens.critics
    start, targets = time.perf_counter(), None
    episodes = episode_bounds(m.buffer) if s.lam > 0 else []
    ens.online.train()
    for step in range(s.steps):
        if s.lam > 0 and step % s.refresh == 0:
            targets = lambda_targets(ens, m, policy, theta, s.lam, s.twin, episodes)
        index = m.buffer.sample_torch(ens.sampler, (K, s.batch))
        b = m.buffer.gather(index, policy.normalizer, ens.dtype)
        if targets is not None:
            y = torch.gather(targets, 1, index)
        else:
            one_step = TDBatch(b.obs, b.actions, b.rewards / env.reward_scale,
                               env.gamma * (1 - b.terminated), b.next_obs)
            y = ens.td_targets(one_step, theta, policy, s.twin)
        ens.regress(b.obs, b.actions, y, s.tau, s.every)
    ens.online.eval()
    ens.version += 1
    return ens, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = []
    for path in args.checkpoints:
        m = load(path)
        for name, schedule in SCHEDULES.items():
            ens, seconds = train(m, schedule, args.seed)
            trained = copy.copy(m)
            trained.ensemble = ens
            d = decompose(trained)
            rows.append({"checkpoint": str(path), "iteration": d["iteration"], "schedule": name,
                         "seconds": seconds, **{k: d[k] for k in ("r2_median", "r2_aggregate",
                                                                  "spread")}})
            print(f"{path.name} {name}: {seconds:.0f} s, critic R² "
                  f"{d['r2_median']['as run']:+.3f}, aggregate {d['r2_aggregate']['as run']:+.3f} "
                  f"(fitted offset {d['r2_aggregate']['as run, fitted offset']:+.3f}), residual "
                  f"spread {np.median(d['spread']['residual']):.2f}", flush=True)
    print("\nMedians over the checkpoints:")
    for name in SCHEDULES:
        mine = [r for r in rows if r["schedule"] == name]
        print(f"  {name}: critic R² {np.median([r['r2_median']['as run'] for r in mine]):+.3f}, "
              f"aggregate {np.median([r['r2_aggregate']['as run'] for r in mine]):+.3f}, "
              f"fitted offset {np.median([r['r2_aggregate']['as run, fitted offset'] for r in mine]):+.3f}, "
              f"residual spread {np.median([np.median(r['spread']['residual']) for r in mine]):.2f}, "
              f"{np.median([r['seconds'] for r in mine]):.0f} s")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
