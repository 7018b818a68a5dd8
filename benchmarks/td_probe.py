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
- `residual`: residual-gradient TD (Baird 1995): the loss (Q(s, a) − r/scale − γ(1 − terminated)
  Q(s′, π_θ(s′)))², each network its own bootstrap, differentiated through both terms, so it
  minimizes the squared Bellman residual itself, which in a deterministic simulator is unbiased
  (the validated networks are the online ones: τ = 1 every step).

Each can sample the whole replay buffer (as ABS does) or only the window policies' own episodes
(`rows="window"`), the transitions whose residuals the window R² sums; and each can train new
critics of a given width from scratch (`fresh`) instead of the checkpoint's, to ask whether the
width (64 here, 256 in the paper) limits what TD reaches.

Not an ABS option: a probe, with its seconds (the refresh of every row is its main cost).

    python benchmarks/td_probe.py CKPT.zip ... [--out results/td-probe.json]
    python benchmarks/td_probe.py --from-json A.json ... --plot frontier.png [--exact EXACT.json]

The plot is the frontier: each schedule's median aggregate R² against its median seconds, with
the goal (0.5) and, from exact_critic.py's JSON of the same run, what Q^{π_θ} itself scores
(stacked weights, median over the probed checkpoints' iterations).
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

from bps.critics.ensemble import CriticEnsemble
from bps.critics.targets import TDBatch
from critic_quality import load, validated  # a checkpoint's ABS method; its center
from r2_decomposition import decompose, episode_bounds, episodes_of, own_episodes


class Schedule(NamedTuple):
    steps: int
    batch: int
    lam: float = 0.0  # 0: one-step TD
    refresh: int = 250
    tau: float = 0.005
    every: int = 2
    lr: float = 3e-4
    twin: str = "min"
    rows: str = "buffer"  # or "window": the window policies' own episodes only
    loss: str = "td"  # or "residual": residual-gradient TD
    fresh: int = 0  # > 0: new critics of this width, trained from scratch (not the checkpoint's)


SCHEDULES = {
    "td 440x64 (abs's Swimmer iteration)": Schedule(440, 64),
    "td 2000x256": Schedule(2000, 256),
    "lambda 0.97, 2000x256": Schedule(2000, 256, lam=0.97),
    "fqe: hard sync every 250, 2000x256": Schedule(2000, 256, tau=1.0, every=250),
    "td 2000x256, window rows": Schedule(2000, 256, rows="window"),
    "td 2000x256, twin mean, tau 0.05/1": Schedule(2000, 256, tau=0.05, every=1, twin="mean"),
    "td 1000x256, window rows": Schedule(1000, 256, rows="window"),
    "td 2000x128, window rows": Schedule(2000, 128, rows="window"),
    "td 1000x128, window rows": Schedule(1000, 128, rows="window"),
    "td 520x64 (abs's Hopper iteration)": Schedule(520, 64),
    "td 520x64, window rows": Schedule(520, 64, rows="window"),
    "td 520x256, window rows": Schedule(520, 256, rows="window"),
    "td 5000x256": Schedule(5000, 256),
    "td 5000x256, window rows": Schedule(5000, 256, rows="window"),
    "fqe every 250, 2000x256, window rows": Schedule(2000, 256, tau=1.0, every=250, rows="window"),
    "td 5000x256, fresh 64 wide": Schedule(5000, 256, fresh=64),
    "td 5000x256, fresh 256 wide": Schedule(5000, 256, fresh=256),
    "residual 2000x256, window rows": Schedule(2000, 256, tau=1.0, every=1, rows="window",
                                               loss="residual", twin="mean"),
    "lambda 0.97, 2000x256, window rows": Schedule(2000, 256, lam=0.97, rows="window"),
}
SESSION_21 = ["td 440x64 (abs's Swimmer iteration)", "td 2000x256", "lambda 0.97, 2000x256",
              "fqe: hard sync every 250, 2000x256"]
"""What runs without --schedules: session 21's table (results/r2-decomposition/td-probe-swimmer-s1.*)."""


def window_rows(m: Any) -> torch.Tensor:
    """The replay rows of the window policies' own episodes (found by their sampled states)."""
    index, bounds = episodes_of(m)
    own = {e for sample in m.samples[-m.config.bo.window:] for e in own_episodes(index, sample)}
    return torch.as_tensor(np.concatenate([np.arange(*bounds[e]) for e in sorted(own)]))


def residual_step(ens: Any, b: Any, theta: torch.Tensor, policy: Any, env: Any) -> float:
    """One Adam step of residual-gradient TD on the `K x B` batch `b`, then a hard target copy."""
    K, B = ens.critics, b.obs.shape[1]
    x = torch.cat([b.obs, b.actions], -1).repeat_interleave(2, 0)
    x_next = torch.cat([b.next_obs, policy.actions(theta, b.next_obs)], -1).repeat_interleave(2, 0)
    q = ens.online(x, ens.generator).reshape(K, 2, B)
    q_next = ens.online(x_next, ens.generator).reshape(K, 2, B)
    discount = env.gamma * (1 - b.terminated)
    residual = q - (b.rewards / env.reward_scale).unsqueeze(1) - discount.unsqueeze(1) * q_next
    loss = (residual ** 2).mean(-1).sum()
    ens.optimizer.zero_grad(set_to_none=True)
    loss.backward()
    ens.optimizer.step()
    ens.steps += 1
    ens._polyak(1.0)
    return float(loss.detach())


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
    if s.fresh:
        a = m.config.abs
        ens = CriticEnsemble(a.critics, m.spec.obs_dim, m.spec.act_dim, s.fresh, a.dropout, s.lr,
                             seed, ens.dtype)
    ens.sampler.manual_seed(seed)
    ens.generator.manual_seed(seed + 7)
    ens.lr = s.lr
    ens.reset_optimizer()
    center, policy = validated(m)
    theta, env, K = torch.as_tensor(center, dtype=ens.dtype), m.config.env, ens.critics
    start, targets = time.perf_counter(), None
    episodes = episode_bounds(m.buffer) if s.lam > 0 else []
    rows = window_rows(m) if s.rows == "window" else None
    ens.online.train()
    for step in range(s.steps):
        if s.lam > 0 and step % s.refresh == 0:
            targets = lambda_targets(ens, m, policy, theta, s.lam, s.twin, episodes)
        if rows is None:
            index = m.buffer.sample_torch(ens.sampler, (K, s.batch))
        else:
            index = rows[torch.randint(0, len(rows), (K, s.batch), generator=ens.sampler)]
        b = m.buffer.gather(index, policy.normalizer, ens.dtype)
        if s.loss == "residual":
            residual_step(ens, b, theta, policy, env)
            continue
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


def plot(rows: list[dict[str, Any]], exact: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.8))
    markers = "osD^v<>phXP*"
    for i, name in enumerate(dict.fromkeys(r["schedule"] for r in rows)):
        mine = [r for r in rows if r["schedule"] == name]
        x = float(np.median([r["seconds"] for r in mine]))
        y = float(np.median([r["r2_aggregate"]["as run"] for r in mine]))
        ax.scatter(x, y, marker=markers[i % len(markers)], label=name)
    iterations = {r["iteration"] for r in rows}
    same = [e["stacked"] for e in exact if e["iteration"] in iterations]
    if same:
        ax.axhline(float(np.median(same)), color="tab:green", ls="--",
                   label=f"exact critic Q^π (stacked), median of {len(same)} checkpoints")
    ax.axhline(0.5, color="tab:red", ls=":", label="issue 14's goal")
    ax.set_xscale("log")
    ax.set_xlabel("critic training seconds on the checkpoint (median, one core)")
    ax.set_ylabel("aggregated window R², as run (median)")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="*")
    parser.add_argument("--from-json", type=Path, nargs="+", default=[])
    parser.add_argument("--plot", type=Path)
    parser.add_argument("--exact", type=Path, help="exact_critic.py's JSON of the same run")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--schedules", nargs="+", choices=list(SCHEDULES), default=SESSION_21,
                        metavar="NAME", help="which of SCHEDULES to run (default: session 21's four)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rows = [r for f in args.from_json for r in json.loads(f.read_text())]
    for path in args.checkpoints:
        m = load(path)
        for name in args.schedules:
            ens, seconds = train(m, SCHEDULES[name], args.seed)
            trained = copy.copy(m)
            trained.ensemble = ens
            d = decompose(trained)
            rows.append({"checkpoint": str(path), "iteration": d["iteration"], "schedule": name,
                         "seconds": seconds, **{k: d[k] for k in ("r2_median", "r2_aggregate",
                                                                  "spread")}})
            print(f"{path.name} {name}: {seconds:.0f} s, critic R² "
                  f"{d['r2_median']['as run']:+.3f}, aggregate {d['r2_aggregate']['as run']:+.3f} "
                  f"(fitted offset {d['r2_aggregate']['as run, fitted offset']:+.3f}, all states "
                  f"{d['r2_aggregate']['all states, fitted offset']:+.3f}), spread: residual "
                  f"{np.median(d['spread']['residual']):.2f}, anchor "
                  f"{np.median(d['spread']['anchor']):.2f}", flush=True)
    print("\nMedians over the checkpoints:")
    for name in dict.fromkeys(r["schedule"] for r in rows):
        mine = [r for r in rows if r["schedule"] == name]
        print(f"  {name}: critic R² {np.median([r['r2_median']['as run'] for r in mine]):+.3f}, "
              f"aggregate {np.median([r['r2_aggregate']['as run'] for r in mine]):+.3f}, "
              f"fitted offset {np.median([r['r2_aggregate']['as run, fitted offset'] for r in mine]):+.3f}, "
              f"all states {np.median([r['r2_aggregate']['all states, fitted offset'] for r in mine]):+.3f}, "
              f"residual spread {np.median([np.median(r['spread']['residual']) for r in mine]):.2f}, "
              f"{np.median([r['seconds'] for r in mine]):.0f} s")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))
    if args.plot:
        plot(rows, json.loads(args.exact.read_text()) if args.exact else [], args.plot)


if __name__ == "__main__":
    main()
