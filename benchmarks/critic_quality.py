"""Critic quality against critic seconds, per candidate critic configuration, on saved ABS runs.

For every checkpoint (a `checkpoint.zip` of an ABS run, or a copy of one) and every candidate
configuration (ABSConfig fields), replay one iteration of critic work from the logged critics:
the reset rule at the new center, then td_steps_center + N·td_steps_query TD steps against the
checkpoint's last center with the candidate's options. Then measure:

- window R² of each critic and of the aggregated prediction (each window policy on its own
  states, as ABS validates), and the validation time of one datum;
- test R²: the aggregated m_θ on `--queries` fresh policies θ + 2σ·N(0, I) against their fresh
  returns (`--fresh` episodes each);
- the cosine between ∇m_θ(θ) and central finite differences of J at θ (`--grad-episodes`
  common-seed episodes per side, step `--grad-step`): the direction ABS steps in;
- critic seconds per iteration: training + (N + 1) validations.

The fresh rollouts are played once per checkpoint and shared by all candidates.

    python benchmarks/critic_quality.py CKPT.zip ... --seeds 0 1 --out results/critic-quality.json \\
        --plot results/critic-frontier.png
    python benchmarks/critic_quality.py --from-json A.json B.json --plot results/critic-frontier.png
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from bps.config import ABSConfig
from bps.critics.advantage_mean import AdvantageMean
from bps.critics.state_sample import StateSample
from bps.critics.targets import CenterReturns, TDProblem
from bps.critics.validation import (
    aggregated,
    critic_weights,
    held_out_r_squared,
    predict_returns,
    r_squared,
)
from bps.envs.evaluator import EvalJob, Evaluator
from bps.policies.linear import LinearPolicy
from bps.policies.torch_form import PolicyForm
from bps.run.checkpoint import load_checkpoint

CANDIDATES: dict[str, dict[str, Any]] = {
    "cpu-v1": {},
    "mean-target": {"twin_target": "mean", "tau": 0.05, "target_every": 1},
    "fqe-50": {"twin_target": "mean", "tau": 1.0, "target_every": 50},
    "mc-25": {"minibatch_indices": "torch", "center_return_fraction": 0.25,
              "twin_target": "mean", "tau": 0.05, "target_every": 1},
    "mc-50": {"minibatch_indices": "torch", "center_return_fraction": 0.5,
              "twin_target": "mean", "tau": 0.05, "target_every": 1},
    "mc-25-recent-25": {"minibatch_indices": "torch", "center_return_fraction": 0.25,
                        "recent_fraction": 0.25, "twin_target": "mean", "tau": 0.05,
                        "target_every": 1},
    "mc-25-lr-1e-3": {"minibatch_indices": "torch", "center_return_fraction": 0.25,
                      "twin_target": "mean", "tau": 0.05, "target_every": 1, "critic_lr": 1e-3},
    "mc-25-2x": {"minibatch_indices": "torch", "center_return_fraction": 0.25,
                 "twin_target": "mean", "tau": 0.05, "target_every": 1, "td_steps_center": 400,
                 "td_steps_query": 40},
    "mean-target-2x": {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                       "td_steps_center": 400, "td_steps_query": 40},
    "mean-target-lr-1e-3": {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                            "critic_lr": 1e-3},
    "mean-target-recent-50": {"minibatch_indices": "torch", "recent_fraction": 0.5,
                              "twin_target": "mean", "tau": 0.05, "target_every": 1},
    "mean-target-val-64": {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                           "validation_states": 64},
    "mean-target-lr-1e-3-val-64": {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                                   "critic_lr": 1e-3, "validation_states": 64},
    "stacked": {"aggregation": "stacked"},
    "mean-target-stacked": {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                            "aggregation": "stacked"},
    "mean-target-lr-1e-3-stacked": {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                                    "critic_lr": 1e-3, "aggregation": "stacked"},
    "mc-25-stacked": {"minibatch_indices": "torch", "center_return_fraction": 0.25,
                      "twin_target": "mean", "tau": 0.05, "target_every": 1,
                      "aggregation": "stacked"},
    "mc-25-val-64": {"minibatch_indices": "torch", "center_return_fraction": 0.25,
                     "twin_target": "mean", "tau": 0.05, "target_every": 1,
                     "validation_states": 64},
}


def subsample(sample: StateSample, m: int, rng: np.random.Generator) -> StateSample:
    """An unbiased m-state sample ∝ the weights (as StateSample.from_episodes draws)."""
    if m <= 0 or len(sample.weights) <= m:
        return sample
    w = sample.weights
    index = rng.choice(len(w), size=m, replace=True, p=w / w.sum())
    return StateSample(sample.states[index], np.full(m, w.sum() / m))


def load(path: Path) -> Any:
    """The method of the checkpoint file (or run folder) `path`."""
    return load_checkpoint(path).method


def validated(m: Any) -> tuple[np.ndarray, PolicyForm]:
    """The center θ and the policy form (with its normalizer) that a checkpoint's critics were
    last validated for. A checkpoint is written after the iteration's step, so `m.theta` (and,
    with observation normalization, `m.normalizer`) already belong to the next iteration, while
    the critics, their window and Ĵ(θ) (`m.center_return`) are still this one's; the advantage
    mean keeps what they were scored with. Scoring the critics against `m.theta` judges them for
    a center they were not trained for (session 21 found scripts that did)."""
    advantages = m.mean.advantages
    return advantages.center.double().numpy(), advantages.policy


def measure(m: Any, settings: ABSConfig, seed: int, center: np.ndarray, center_return: float,
            center_eps: list, queries: np.ndarray, query_J: np.ndarray, fresh_center: float,
            fd_grad: np.ndarray | None) -> dict[str, Any]:
    env, window, N = m.config.env, m.config.bo.window, m.config.bo.queries
    ens = copy.deepcopy(m.ensemble)
    ens.generator.manual_seed(1000 + seed)
    ens.sampler.manual_seed(2000 + seed)
    ens.lr = settings.critic_lr
    ens.reset_optimizer()
    if settings.reset_worst and m.r2.min() < 0:
        ens.reinitialize(int(np.argmin(m.r2)))
    policy = PolicyForm(m.spec.act_dim, m.spec.obs_dim, m.normalizer, m.config.policy.squash,
                        ens.dtype)
    problem = TDProblem(center, policy, env.gamma, env.reward_scale)
    returns = None
    if settings.center_return_fraction > 0:
        returns = CenterReturns.from_episodes(center_eps, m.spec.action_low, m.spec.action_high,
                                              env.gamma, env.reward_scale, policy)
    rng = np.random.default_rng(seed)
    start = time.perf_counter()
    ens.train(settings.td_steps_center + N * settings.td_steps_query, m.buffer, problem, settings,
              rng, returns)
    train_s = time.perf_counter() - start
    X, y = np.stack(m.X[-window:]), np.array(m.y[-window:])
    samples = [subsample(s, settings.validation_states, rng) for s in m.samples[-window:]]
    start = time.perf_counter()
    pred = predict_returns(ens, X, samples, center, center_return, policy)
    r2 = r_squared(y, pred)
    rule = settings.aggregation
    w = critic_weights(y, pred, center_return, rule)
    mean = AdvantageMean(ens, w, center, fresh_center, m.center_sample, policy)
    validate_s = time.perf_counter() - start
    out = {"r2_critics": np.round(r2, 3).tolist(),
           "r2_aggregate": float(r_squared(y, aggregated(w, pred, center_return, rule)[None])[0]),
           "r2_held_out": held_out_r_squared(y, pred, center_return, rule),
           "weight_sum": float(w.sum()),
           "test_r2": float(r_squared(query_J, mean(queries)[None])[0]),
           "train_s": train_s, "validate_s": validate_s,
           "critic_s_per_iteration": train_s + (N + 1) * validate_s}
    if fd_grad is not None:
        g = mean.gradient(center)
        out["grad_cos"] = float(g @ fd_grad / (np.linalg.norm(g) * np.linalg.norm(fd_grad) + 1e-300))
        out["grad_norm_ratio"] = float(np.linalg.norm(g) / (np.linalg.norm(fd_grad) + 1e-300))
    return out


def main() -> None:
    p = argparse.ArgumentParser()
    p.add_argument("checkpoints", type=Path, nargs="*")
    p.add_argument("--from-json", type=Path, nargs="*", default=[],
                   help="summarize and plot rows saved by earlier runs instead of measuring")
    p.add_argument("--candidates", nargs="*", default=list(CANDIDATES))
    p.add_argument("--seeds", type=int, nargs="*", default=[0])
    p.add_argument("--queries", type=int, default=12)
    p.add_argument("--fresh", type=int, default=3)
    p.add_argument("--center-episodes", type=int, default=3)
    p.add_argument("--grad-episodes", type=int, default=1)
    p.add_argument("--grad-step", type=float, default=0.01)
    p.add_argument("--out", type=Path, default=Path("results/critic-quality.json"))
    p.add_argument("--plot", type=Path, default=None)
    args = p.parse_args()
    torch.set_num_threads(1)
    rows: list[dict[str, Any]] = [r for f in args.from_json for r in json.loads(f.read_text())]
    for path in args.checkpoints:
        m = load(path)
        window = m.config.bo.window
        centers = [i for i, s in enumerate(m.center_noise[-window:]) if s is not None]
        center = m.X[-window:][centers[-1]]
        center_return = m.y[-window:][centers[-1]]
        task = m.config.task
        d = len(center)

        def policy(theta: np.ndarray, m: Any = m) -> LinearPolicy:
            return LinearPolicy(theta, m.normalizer, m.spec.action_low, m.spec.action_high)

        rng = np.random.default_rng(123)
        queries = center + 2 * m.config.bo.sigma * rng.standard_normal((args.queries, d))
        with Evaluator(m.config.env, workers=1) as ev:
            seeds = tuple(int(s) for s in rng.integers(2**31, size=args.center_episodes))
            center_eps = ev([EvalJob(policy(center), seeds)])[0]
            jobs = [EvalJob(policy(x), tuple(int(s) for s in rng.integers(2**31, size=args.fresh)),
                            False) for x in queries]
            query_J = np.array([np.mean([e.objective for e in g]) for g in ev(jobs)])
            fd_grad = None
            if args.grad_episodes > 0:
                gseeds = tuple(int(s) for s in rng.integers(2**31, size=args.grad_episodes))
                jobs = [EvalJob(policy(center + sign * args.grad_step * e), gseeds, False)
                        for e in np.eye(d) for sign in (1, -1)]
                J = np.array([np.mean([e.objective for e in g]) for g in ev(jobs)]).reshape(-1, 2)
                fd_grad = (J[:, 0] - J[:, 1]) / (2 * args.grad_step)
        fresh_center = float(np.mean([e.objective for e in center_eps]))
        print(f"{path.name}: {task} iteration {m.iteration}, query J std {query_J.std():.4f}",
              flush=True)
        for name in args.candidates:
            settings = dataclasses.replace(m.config.abs, **CANDIDATES[name])
            for seed in args.seeds:
                r = measure(m, settings, seed, center, center_return, center_eps, queries, query_J,
                            fresh_center, fd_grad)
                row = {"checkpoint": path.name, "task": task, "iteration": m.iteration,
                       "candidate": name, "seed": seed, **r}
                rows.append(row)
                print(f"  {name:18s} seed {seed}: R² agg {r['r2_aggregate']:7.3f} "
                      f"held out {r['r2_held_out']:7.3f} Σw {r['weight_sum']:.2f} "
                      f"critics {r['r2_critics']} test {r['test_r2']:7.3f} "
                      f"cos {r.get('grad_cos', float('nan')):6.3f} "
                      f"{r['critic_s_per_iteration']:.2f} s (train {r['train_s']:.2f})", flush=True)
    if args.checkpoints:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))
    summary(rows)
    if args.plot is not None:
        plot(rows, args.plot)


def summary(rows: list[dict[str, Any]]) -> None:
    print("\n| task | candidate | median R² aggregate | held out | median critic R² | median test R² "
          "| median cos(∇m, ∇J) | critic s / iteration | n |")
    print("|---|---|---|---|---|---|---|---|---|")
    for task in sorted({r["task"] for r in rows}):
        for name in dict.fromkeys(r["candidate"] for r in rows):
            sel = [r for r in rows if r["task"] == task and r["candidate"] == name]
            if not sel:
                continue
            med = lambda key, sel=sel: float(np.median([r[key] for r in sel if key in r]))  # noqa: E731
            critics = float(np.median([x for r in sel for x in r["r2_critics"]]))
            print(f"| {task} | {name} | {med('r2_aggregate'):.3f} | {med('r2_held_out'):.3f} | "
                  f"{critics:.3f} | "
                  f"{med('test_r2'):.3f} | {med('grad_cos') if 'grad_cos' in sel[0] else float('nan'):.3f} "
                  f"| {med('critic_s_per_iteration'):.2f} | {len(sel)} |")


def plot(rows: list[dict[str, Any]], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = sorted({r["task"] for r in rows})
    fig, axes = plt.subplots(1, len(tasks), figsize=(6 * len(tasks), 4.5), squeeze=False)
    for ax, task in zip(axes[0], tasks, strict=True):
        for name in dict.fromkeys(r["candidate"] for r in rows):
            sel = [r for r in rows if r["task"] == task and r["candidate"] == name]
            if not sel:
                continue
            x = np.median([r["critic_s_per_iteration"] for r in sel])
            y = np.median([r["r2_aggregate"] for r in sel])
            ax.scatter(x, y)
            ax.annotate(name, (x, y), fontsize=7)
        ax.set_xscale("log")
        ax.set_xlabel("critic seconds per iteration (median)")
        ax.set_ylabel("aggregated window R² (median)")
        ax.axhline(0.0, color="grey", lw=0.5)
        ax.set_title(task)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)


if __name__ == "__main__":
    main()
