"""Why is ABS's critic R² low? Diagnose the critics of a finished (or interrupted) ABS run.

From the run's checkpoint, take the last center θ of the GP window and its critics, then:

1. **Q against Monte Carlo.** Play θ on fresh episodes and compare Q̄_k(s_t, π_θ(s_t)) with the
   discounted scaled return-to-go G_t = Σ_{t'≥t} γ^{t'−t} r_{t'}/scale (R², bias, at t = 0).
2. **Window predictions.** For every window policy x_i: its logged objective y_i (1 rollout),
   a fresh estimate J_i (`--fresh` rollouts), and each critic's prediction ŷ_i (performance-
   difference lemma on x_i's own states). R² of ŷ against y and against J; R² of y against J
   (the ceiling set by rollout noise); R² of the constant Ĵ(θ) (what ŷ is when the critics' Q
   is flat in the action).
3. **The gradient** (`--grad-episodes`): the cosine between each critic's ∇m_θ(θ) and central
   finite differences of J along every coordinate (common seeds).
4. **Other training.** Train copies of the critics for more TD steps against θ, with other
   Polyak rates, twin rules or data (`--extra`), and repeat 1–3, to tell a short critic budget
   from a flaw of the estimator.

    python benchmarks/critic_diagnosis.py benchmarks/out/results/abs-swimmer-s0 \
        --fresh 3 --grad-episodes 3 --extra 5000 5000:0.05:1:twinmean
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from bps.critics.advantage_mean import AdvantageMean
from bps.critics.state_sample import StateSample
from bps.critics.targets import TDProblem
from bps.critics.validation import predict_returns, r_squared
from bps.envs.evaluator import EvalJob, Evaluator
from bps.policies.linear import LinearPolicy
from bps.policies.torch_form import PolicyForm
from bps.run.checkpoint import load_checkpoint


def returns_to_go(rewards: np.ndarray, gamma: float, scale: float) -> np.ndarray:
    g, out = 0.0, np.zeros(len(rewards))
    for t in range(len(rewards) - 1, -1, -1):
        g = rewards[t] / scale + gamma * g
        out[t] = g
    return out


def q_vs_monte_carlo(ensemble, normalizer, theta, episodes, gamma, scale, act_dim):
    obs = np.concatenate([e.transitions.observations for e in episodes])
    G = np.concatenate([returns_to_go(e.transitions.rewards, gamma, scale) for e in episodes])
    start = np.cumsum([0] + [e.length for e in episodes])[:-1]
    o = torch.as_tensor(normalizer(obs), dtype=ensemble.dtype)
    W = torch.as_tensor(theta, dtype=ensemble.dtype).reshape(act_dim, -1)
    with torch.no_grad():
        q = ensemble.q_mean(o, torch.tanh(o @ W.T)).double().numpy()  # K x T
    return {"r2_q_vs_G": np.round(r_squared(G, q), 3).tolist(),
            "bias_mean": np.round((q - G).mean(1), 4).tolist(),
            "G0": np.round(G[start], 4).tolist(), "Q0": np.round(q[:, start].mean(0), 4).tolist(),
            "G_range": [round(float(G.min()), 4), round(float(G.max()), 4)]}


def window_report(method, ensemble, center, center_return, form, fresh):
    """`ensemble`'s predictions of the window's returns (each policy on its own states)."""
    window = method.config.bo.window
    X, y = np.stack(method.X[-window:]), np.array(method.y[-window:])
    pred = predict_returns(ensemble, X, method.samples[-window:], center, center_return, form)
    out = {"r2_pred_vs_y": np.round(r_squared(y, pred), 3).tolist(),
           "r2_const_vs_y": round(float(r_squared(y, np.full((1, len(y)), center_return))[0]), 3),
           "y_std": round(float(y.std()), 4), "y_mean": round(float(y.mean()), 4),
           "center_return": round(center_return, 4),
           "pred_std": np.round(pred.std(1), 4).tolist(),
           "corr_pred_y": np.round([np.corrcoef(p, y)[0, 1] for p in pred], 3).tolist()}
    if fresh is not None:
        out |= {"r2_pred_vs_J": np.round(r_squared(fresh, pred), 3).tolist(),
                "r2_y_vs_J": round(float(r_squared(fresh, y[None])[0]), 3),
                "corr_pred_J": np.round([np.corrcoef(p, fresh)[0, 1] for p in pred], 3).tolist()}
    return out


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("run", type=Path)
    parser.add_argument("--fresh", type=int, default=5, help="fresh rollouts per window policy")
    parser.add_argument("--center-episodes", type=int, default=5)
    parser.add_argument("--grad-episodes", type=int, default=0,
                        help="also compare ∇m_θ(θ) with central finite differences of J along "
                             "each coordinate (step --grad-step, common seeds)")
    parser.add_argument("--grad-step", type=float, default=0.01)
    parser.add_argument("--extra", nargs="*", default=["2000"],
                        help="variants STEPS[:TAU[:EVERY[:scratch][:twinmean]]]: "
                             "train a copy of the critics STEPS more TD steps with Polyak TAU every "
                             "EVERY steps, from the "
                             "logged weights or re-initialized ('scratch'), bootstrapping "
                             "from the twin minimum or, with 'twinmean', the twin mean")
    args = parser.parse_args()
    torch.set_num_threads(1)
    state = load_checkpoint(args.run)
    m = state.method
    env, a, spec = m.config.env, m.config.abs, m.spec
    window = m.config.bo.window
    centers = [i for i, s in enumerate(m.center_noise[-window:]) if s is not None]
    ic = centers[-1]
    center = m.X[-window:][ic]
    center_return = m.y[-window:][ic]
    # With observation normalization the last center was played with the normalizer before the
    # last end-of-iteration update, which the checkpoint does not keep; the current one differs
    # by one iteration's states (a small shift for the diagnosis).
    normalizer = m.normalizer
    form = PolicyForm(spec.act_dim, spec.obs_dim, normalizer, m.config.policy.squash)
    print(f"iteration {m.iteration}, window {len(m.X[-window:])}, center at window index {ic}, "
          f"buffer {m.buffer.size}, TD steps so far {m.ensemble.steps}")

    def policy(theta):
        return LinearPolicy(theta, normalizer, spec.action_low, spec.action_high)

    rng = np.random.default_rng(123)
    with Evaluator(env, workers=1) as ev:
        seeds = tuple(int(s) for s in rng.integers(2**31, size=args.center_episodes))
        center_eps = ev([EvalJob(policy(center), seeds)])[0]
        fresh = None
        if args.fresh > 0:
            jobs = [EvalJob(policy(x), tuple(int(s) for s in rng.integers(2**31, size=args.fresh)),
                            False) for x in m.X[-window:]]
            fresh = np.array([np.mean([e.objective for e in g]) for g in ev(jobs)])
        fd_grad = None
        if args.grad_episodes > 0:
            gseeds = tuple(int(s) for s in rng.integers(2**31, size=args.grad_episodes))
            jobs = []
            for j in range(len(center)):
                for sign in (1, -1):
                    x = center.copy()
                    x[j] += sign * args.grad_step
                    jobs.append(EvalJob(policy(x), gseeds, False))
            J = np.array([np.mean([e.objective for e in g]) for g in ev(jobs)]).reshape(-1, 2)
            fd_grad = (J[:, 0] - J[:, 1]) / (2 * args.grad_step)
    print("center fresh objective", round(float(np.mean([e.objective for e in center_eps])), 4),
          "logged", round(center_return, 4))
    results = {}
    variants = [("as logged", m.ensemble, 0, a.tau, a.target_every, "min")]
    for spec_text in args.extra:
        parts = spec_text.split(":")
        steps = int(parts[0])
        tau = float(parts[1]) if len(parts) > 1 else a.tau
        every = int(parts[2]) if len(parts) > 2 else a.target_every
        ens = copy.deepcopy(m.ensemble)
        twin = "mean" if "twinmean" in parts else "min"
        if "scratch" in parts:
            for k in range(ens.critics):
                ens.reinitialize(k)
        variants.append((f"{spec_text} (steps:tau:every)", ens, steps, tau, every, twin))
    for name, ens, extra, tau, every, twin in variants:
        if extra:
            ens.reset_optimizer()
            start = time.perf_counter()
            settings = dataclasses.replace(a, tau=tau, target_every=every, twin_target=twin)
            ens.train(extra, m.buffer, TDProblem(center, form, env.gamma, env.reward_scale),
                      settings, np.random.default_rng(0))
            print(f"{name}: {time.perf_counter() - start:.1f} s of training")
        results[name] = {
            "q_vs_mc": q_vs_monte_carlo(ens, normalizer, center, center_eps, env.gamma,
                                        env.reward_scale, spec.act_dim),
            "window": window_report(m, ens, center, center_return, form, fresh)}
        if fd_grad is not None:
            sample = StateSample.from_episodes(center_eps, a.max_states, np.random.default_rng(1))
            cr = float(np.mean([e.objective for e in center_eps]))
            per_critic = []
            for k in range(ens.critics):
                w = np.zeros(ens.critics)
                w[k] = 1.0
                g = AdvantageMean(ens, w, center, cr, sample, form).gradient(center)
                per_critic.append(g)
            G = np.stack(per_critic)
            cos = G @ fd_grad / (np.linalg.norm(G, axis=1) * np.linalg.norm(fd_grad))
            results[name]["gradient"] = {
                "cos_per_critic": np.round(cos, 3).tolist(),
                "cos_mean_critic": round(float(G.mean(0) @ fd_grad / np.linalg.norm(G.mean(0))
                                               / np.linalg.norm(fd_grad)), 3),
                "norm_ratio": np.round(np.linalg.norm(G, axis=1) / np.linalg.norm(fd_grad), 3).tolist()}
        r = results[name]
        print(f"--- {name}: Q0/G0 {np.mean(r['q_vs_mc']['Q0']) / np.mean(r['q_vs_mc']['G0']):.3f}; "
              f"{json.dumps(r)}", flush=True)


if __name__ == "__main__":
    main()
