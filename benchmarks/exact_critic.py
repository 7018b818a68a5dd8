"""The window R² that an exact critic would score: Q^{π_θ} itself, measured in the simulator.

ABS scores its critics by predicting each window policy's measured score y_i on its own
episodes (ALGORITHM §6). Along such an episode the prediction telescopes (r2_decomposition.py):

    ŷ_i − Ĵ(θ) = G_i − V(s_0) + γ^T (1 − terminated) V(s_T) + Σ_t γ^t ε_t,

and an exact critic, Q = Q^{π_θ}, has no Bellman residuals ε_t. Its prediction is then

    ŷ_i = Ĵ(θ) + G_i − V^{π_θ}(s_0) + γ^T (1 − terminated) V^{π_θ}(s_T),

so its error y_i − ŷ_i is V^{π_θ}(s_0) − Ĵ(θ) (less the tail): how much the center's own return
from x_i's start state differs from the center's measured mean. When the window's scores spread
little more than the start states move a return, even an exact critic scores a low R².

MuJoCo's dynamics are deterministic given the state, so V^{π_θ}(s) is one rollout of the center
from s. This script restores every window episode's first and last state from the replay
buffer and rolls the center out from them (for `horizon` steps, γ^horizon < 1e-5, as the critics'
targets bootstrap through time limits), then scores the exact critic as ABS scores its critics:
anchored at Ĵ(θ) (the paper's weights, which sum to 1), with stacked weights, with a fitted
offset, and held out. It checks its own restoration by replaying each window policy from the
restored start: the replayed score must equal the stored one.

The prediction is along the actions each window policy played, i.e. as ABS scores with
`--abs.window-normalizer measured`. On tasks without observation normalization (Swimmer) that
is also the default; on those with it (Hopper) the default `current` scores each older window
policy as another controller (r2_ceiling.py), which this script does not compute.

The observation must be qpos[skip:] followed by qvel, with the skipped positions (x, or x and y)
ones that neither the dynamics nor the rewards depend on: true of Swimmer, Hopper, HalfCheetah
and Walker2d in Gymnasium; the script says so and stops where the check fails.

    python benchmarks/exact_critic.py CKPT.zip ... [--out results/exact-critic.json]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from bps.critics.validation import aggregated, fitted_aggregate, held_out_r_squared, r_squared
from bps.envs.make import make_env
from bps.policies.linear import LinearPolicy
from critic_quality import load, validated  # a checkpoint's ABS method; its center
from r2_decomposition import episodes_of, own_episodes


class Simulator:
    """An environment that can be put in a state given by its observation."""

    def __init__(self, env_config: Any) -> None:
        self.env = make_env(dataclasses.replace(env_config, max_episode_steps=None))
        self.u = self.env.unwrapped
        obs, _ = self.env.reset(seed=0)
        model = getattr(self.u, "model", None)  # a MuJoCo environment has one
        self.skip = -1 if model is None else model.nq + model.nv - len(obs)
        if not 0 <= self.skip < getattr(model, "nq", 0) or not np.allclose(self.set(obs), obs,
                                                                             atol=1e-12):
            raise SystemExit(f"{env_config.env_id}: its observation is not qpos[k:] ++ qvel, so a "
                             "state cannot be restored from it; this script supports Swimmer, "
                             "Hopper, HalfCheetah and Walker2d.")

    def set(self, obs: np.ndarray) -> np.ndarray:
        """Put the simulator in the state `obs` describes (skipped positions 0); its observation."""
        nq = self.u.model.nq
        qpos = np.concatenate([np.zeros(self.skip), obs[: nq - self.skip]])
        self.u.set_state(qpos, np.asarray(obs[nq - self.skip:], np.float64))
        return self.u._get_obs()

    def score(self, policy: LinearPolicy, obs: np.ndarray, steps: int, env_config: Any) -> float:
        """Σ_t γ^t (r_t − bonus)/scale of `policy` from state `obs`, for up to `steps` steps."""
        self.env.reset(seed=0)
        o, act = self.set(obs), policy.actor()
        total, discount, c = 0.0, 1.0, env_config
        for _ in range(steps):
            o, r, terminated, _, _ = self.u.step(act(o))
            total += discount * (float(r) - c.survival_bonus) / c.reward_scale
            discount *= c.gamma
            if terminated:
                break
        return total


def exact_predictions(m: Any, sim: Simulator, horizon: int) -> dict[str, Any]:
    """ŷ_i of the exact critic for each window policy, and the replay check."""
    window, env = m.config.bo.window, m.config.env
    X, y = np.stack(m.X[-window:]), np.array(m.y[-window:])
    index, bounds = episodes_of(m)
    center, form = validated(m)
    low, high, squash = m.spec.action_low, m.spec.action_high, m.config.policy.squash
    pi_center = LinearPolicy(center, form.normalizer, low, high, squash)
    a = m.buffer._arrays
    predicted, replay_error, v0 = np.zeros(len(y)), 0.0, []
    for i, (sample, normalizer) in enumerate(zip(m.samples[-window:],
                                                 m.measured_normalizers[-window:], strict=True)):
        own = own_episodes(index, sample)
        pi_i = LinearPolicy(X[i], normalizer, low, high, squash)
        for e in own:
            start, stop = bounds[e]
            s0 = a.obs[start].double().numpy()
            rewards = a.rewards[start:stop].double().numpy() - env.survival_bonus  # as y counts them
            G = float((env.gamma ** np.arange(stop - start) * rewards).sum() / env.reward_scale)
            replay_error = max(replay_error, abs(sim.score(pi_i, s0, stop - start, env) - G))
            V0 = sim.score(pi_center, s0, horizon, env)
            tail = 0.0
            if not bool(a.terminated[stop - 1]):
                sT = a.next_obs[stop - 1].double().numpy()
                tail = env.gamma ** (stop - start) * sim.score(pi_center, sT, horizon, env)
            predicted[i] += (G - V0 + tail) / len(own)
            v0.append(V0)
    J = float(m.center_return)
    return {"y": y, "J": J, "predicted": J + predicted, "replay_error": replay_error,
            "v0_std": float(np.std(v0))}


KEYS = ("anchored", "stacked", "stacked, held out", "stacked, fitted offset",
        "stacked, fitted offset, held out")


def scores(y: np.ndarray, P: np.ndarray, J: float) -> dict[str, float]:
    """R² of the exact critic's predictions `P` as ABS would aggregate them."""
    P = P[None]
    out = {"anchored": float(r_squared(y, P)[0])}
    for name, fit_offset in (("stacked", False), ("stacked, fitted offset", True)):
        w, b = fitted_aggregate(y, P, J, "stacked", fit_offset)
        out[name] = float(r_squared(y, aggregated(w, P, J, "stacked", b)[None])[0])
        out[f"{name}, held out"] = held_out_r_squared(y, P, J, "stacked", fit_offset)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", type=Path, nargs="+")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    rows, sim = [], None
    for path in args.checkpoints:
        m = load(path)
        sim = sim or Simulator(m.config.env)
        horizon = math.ceil(math.log(1e-5) / math.log(m.config.env.gamma))
        p = exact_predictions(m, sim, horizon)
        row = {"checkpoint": str(path), "iteration": int(m.iteration) - 1, "n": len(p["y"]),
               "std_y": float(p["y"].std()), "v0_std": p["v0_std"],
               "replay_error": p["replay_error"], **scores(p["y"], p["predicted"], p["J"])}
        rows.append(row)
        print(f"{path.name} (iteration {row['iteration']}, n {row['n']}): replay error "
              f"{row['replay_error']:.1e}, std y {row['std_y']:.4f}, std V(s0) {row['v0_std']:.4f}; "
              "exact critic R²: " + ", ".join(f"{k} {row[k]:+.3f}" for k in KEYS), flush=True)
    later = [r for r in rows if r["iteration"] >= 3]
    if later:
        print(f"\nMedians over the {len(later)} checkpoints at iteration ≥ 3: " + ", ".join(
            f"{k} {np.median([r[k] for r in later]):+.3f}" for k in KEYS))
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()
