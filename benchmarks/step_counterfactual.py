"""Were ABS's steps better for its critics? One-step counterfactuals on a run's own windows.

    python benchmarks/step_counterfactual.py --task swimmer --seeds 0 1 7 --episodes 1000 \\
        --out results/step-counterfactual/swimmer.jsonl
    python benchmarks/step_counterfactual.py --summary results/step-counterfactual/*.jsonl

Runs `abs` (any ABS preset, `--method`) with one worker and, at every step, asks what the
same window would have given with the critics' weight at zero (m_θ = Ĵ(θ), the prior mean of
`--abs.aggregation flat`). Two GPs are refitted on the window with the same protocol and the
same random starts (`gp_restarts` starts plus the run's own fit as the warm start):

- "critic": the run's own prior mean m_θ (the refit of what the run did), and
- "flat": the critics' weight at zero,

and ABS's step rule is applied to each. Then the center θ, the run's actual next center, and
the two counterfactual next centers are played `--rollouts` times with common episode seeds
(seeds of their own, not the run's), so that each iteration gives a paired difference
J(θ'_critic) − J(θ'_flat) of the discounted objective. The run itself is unchanged: the
refits use their own random generator, and the extra episodes are not in its budget.

Per iteration it logs the fitted noise, output scale and mean length scale of both refits, the
box the noise is fitted in ([σ̂/3, 3σ̂], σ̂ the window's center-rollout spread), the step
lengths, the cosine between the two steps and the four measured objectives (JSON lines).
`--summary` pools the files: per task and seed the mean paired difference with its standard
error, the share of iterations where the critics' step was better, and the medians of the
noise ratio and of the step-length ratio (critic over flat). Where the run logged the critics'
held-out R² (stacked weights, the default), it is kept per iteration too, and the summary says
what the weight gate (`--abs.weight-gate held-out`: a flat prior mean whenever that R² ≤ 0)
would have changed: J(flat) − J(critic) over the steps it would have gated.

Since session 19 each line also holds whether the run's step was capped to the length-scale
bound, and J at half the run's step ("half", the same seeds); the summary gives J(step) −
J(half of it) over the capped steps: whether the cap's length itself cost the run.

Since session 24, a run with a fitted offset (`--abs.mean-offset fitted`, e.g.
`abs-critic-v6`) also refits two anchored arms, the paper's m_θ(θ) = Ĵ(θ) on the same window
and critics: "anchored" (the weights refitted with b = 0, gated by their own held-out R² where
the run gates) and "flat_offset" (the flat mean with the run's offset, Ĵ(θ) + the window's
mean residual; the "flat" arm is always Ĵ(θ), without it). The summary then gives J(offset) −
J(anchored) per seed, with and without the critics, and the two critic fits' output scales,
noises and step lengths: whether the offset itself changes the GP's confidence and the step.

This asks what the critics did to the step the run took, one iteration at a time: whether
their prior mean, through the fit and through ∇m, made the next center better or worse than a
flat prior on the same data. It does not replay the diverging trajectories (that is the flat
arm's sweep, docs/reproduce.md).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from collections import defaultdict
from collections.abc import Sequence
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import wilcoxon

import bps
from bps.configure import config_from_options
from bps.critics.advantage_mean import AdvantageMean
from bps.critics.validation import fitted_aggregate, held_out_r_squared
from bps.envs.make import make_env
from bps.envs.rollout import play_episode
from bps.gp.fit import HyperparameterBounds
from bps.gp.model import GradientGP
from bps.methods.abs import ABS
from bps.report.stats import mean_and_error

SEED_BASE = 7_000_000
"""The counterfactual episodes' seeds start here, far from any run's own episode seeds."""


def flat_mean(method: ABS) -> AdvantageMean:
    """m_θ with every critic's weight at 0: Ĵ(θ), the prior mean of `--abs.aggregation flat`."""
    return AdvantageMean(method.ensemble, np.zeros_like(method.weights), method.theta,
                         method.center_return, method.center_sample, method.policy_form(),
                         advantages=method.advantages)


def offset_arms(method: ABS) -> dict[str, AdvantageMean]:
    """For a run with a fitted offset (`--abs.mean-offset fitted`): "anchored", the prior mean
    it would have had on the same window and critics with the paper's anchor m_θ(θ) = Ĵ(θ) (the
    weights refitted with b = 0, gated by their own held-out R² where the run gates), and
    "flat_offset", the flat mean with the run's offset, Ĵ(θ) + the window's mean residual (the
    run's own mean when its gate closes). Empty for a run without the offset."""
    a = method.config.abs
    if a.mean_offset != "fitted":
        return {}
    y, predictions = method.window_scores()
    weights, _ = fitted_aggregate(y, predictions, method.center_return, method.aggregation,
                                  False, a.critic_score)
    if method.gates and method.gate_closes(held_out_r_squared(
            y, predictions, method.center_return, method.aggregation, False, a.critic_score)):
        weights = np.zeros_like(weights)
    none, offset = fitted_aggregate(y, predictions, method.center_return, "flat", True)
    assert method.center_sample is not None
    mean = partial(AdvantageMean, method.ensemble, center=method.theta,
                   center_return=method.center_return, sample=method.center_sample,
                   policy=method.policy_form(), advantages=method.advantages)
    return {"anchored": mean(weights=weights), "flat_offset": mean(weights=none, offset=offset)}


def signed_rank_p(d: np.ndarray) -> float:
    """Wilcoxon's signed-rank p of paired differences `d` (zeros dropped); NaN below two."""
    return float(wilcoxon(d[d != 0]).pvalue) if (d != 0).sum() > 1 else float("nan")


def cosine(u: np.ndarray, v: np.ndarray) -> float:
    return float(u @ v) / max(float(np.linalg.norm(u) * np.linalg.norm(v)), 1e-300)


def hypers(gp: GradientGP) -> dict[str, float]:
    h = gp.hypers
    return {"noise": float(h.noise), "outputscale": float(h.outputscale),
            "lengthscale_mean": float(h.lengthscale.mean())}


class Counterfactual:
    """Wraps ABS.step: the run's step, then the two refitted steps and their measured returns."""

    def __init__(self, env: Any, rollouts: int, seed: int, log: Path) -> None:
        self.env, self.rollouts, self.seed, self.log = env, rollouts, seed, log

    def objective(self, method: ABS, theta: np.ndarray, iteration: int) -> float:
        env = method.config.env
        seeds = [SEED_BASE + 1000 * iteration + r for r in range(self.rollouts)]
        return float(np.mean([play_episode(self.env, method.policy(theta), s, env.gamma,
                                           env.reward_scale, env.survival_bonus, False).objective
                              for s in seeds]))

    def __call__(self, step: Any, method: ABS, gp: GradientGP,
                 theta: np.ndarray) -> tuple[np.ndarray, dict]:
        actual, metrics = step(method, gp, theta)
        bo, it = method.config.bo, method.iteration
        fits, steps, capped = {}, {}, {}
        means = {"critic": gp.mean, "flat": flat_mean(method), **offset_arms(method)}
        for arm, mean in means.items():
            rng = np.random.default_rng([self.seed, it, 11])  # the same starts for every arm
            fits[arm] = method.fit_window(mean, bo.gp_restarts, gp.hypers, rng)
            steps[arm], arm_metrics = step(method, fits[arm], theta)
            capped[arm] = float(arm_metrics["step/capped"])
        d_critic, d_flat = steps["critic"] - theta, steps["flat"] - theta
        box = HyperparameterBounds.from_data(bo.lengthscale_bounds, 1.0, method.window_noise_std(),
                                             False, bo.noise_floor).noise
        held_out = method.metrics.get("critics/r2_aggregate_held_out")  # stacked or gated runs
        row = {"seed": self.seed, "iteration": it, "noise_box": list(box), "held_out_r2": held_out,
               "capped": metrics["step/capped"],
               "actual": {"noise": float(gp.hypers.noise), "step": float(np.linalg.norm(actual - theta))},
               **{arm: {**hypers(fits[arm]), "step": float(np.linalg.norm(steps[arm] - theta)),
                       "capped": capped[arm]}
                  for arm in fits},
               "cosine_critic_flat": cosine(d_critic, d_flat),
               **({"cosine_critic_anchored": cosine(d_critic, steps["anchored"] - theta)}
                  if "anchored" in steps else {}),
               "J": {"center": self.objective(method, theta, it),
                     "actual": self.objective(method, actual, it),
                     "critic": self.objective(method, steps["critic"], it),
                     **{arm: self.objective(method, steps[arm], it) for arm in steps
                        if arm != "critic"},
                     "half": self.objective(method, theta + (actual - theta) / 2, it)}}
        with self.log.open("a") as f:
            f.write(json.dumps(row) + "\n")
        return actual, metrics


def run_config(method: str, task: str, seed: int, episodes: int,
               options: Sequence[str] = ()) -> bps.Config:
    """The run's configuration: one worker; `options` are `bps run`'s (e.g. ["--bo.queries",
    "4"]), applied over the method's preset."""
    return config_from_options(method, task, ["--episodes", str(episodes), "--workers", "1",
                                              "--seed", str(seed), *options])


def run_seed(method: str, task: str, seed: int, episodes: int, rollouts: int, log: Path,
             options: Sequence[str] = ()) -> None:
    config = run_config(method, task, seed, episodes, options)
    counterfactual = Counterfactual(make_env(config.env), rollouts, seed, log)
    original = ABS.step

    def spy(self: ABS, gp: GradientGP, theta: np.ndarray) -> tuple[np.ndarray, dict]:
        return counterfactual(original, self, gp, theta)

    ABS.step = spy  # type: ignore[method-assign]
    try:
        with tempfile.TemporaryDirectory() as out:
            folder = bps.run(config.replace(run=dataclasses.replace(config.run,
                                                                   out=Path(out) / "run")))
            last = json.loads((folder / "metrics.jsonl").read_text().splitlines()[-1])
    finally:
        ABS.step = original  # type: ignore[method-assign]
    with log.open("a") as f:  # the run's own outcome, to check it against its sweep
        f.write(json.dumps({"seed": seed, "options": list(options),
                            "run": {k: last[k] for k in
                                    ("episodes", "best_objective", "best_return")}}) + "\n")


def summarize(paths: list[Path]) -> None:
    groups: dict[tuple[str, int], list[dict]] = defaultdict(list)
    outcomes: dict[tuple[str, int], float] = {}
    for path in paths:
        for line in path.read_text().splitlines():
            row = json.loads(line)
            if "run" in row:
                outcomes[(path.stem, row["seed"])] = row["run"]["best_objective"]
            else:
                groups[(path.stem, row["seed"])].append(row)
    print("| run | seed | steps | J(critic) − J(flat): mean ± SE | median | critic better | "
          "J(actual) − J(center) | noise critic / flat: median | step length critic / flat: "
          "median | cosine critic, flat: median | run's best discounted |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    pooled: dict[str, list[float]] = defaultdict(list)
    gated: dict[str, list[float]] = defaultdict(list)
    halves: dict[str, list[float]] = defaultdict(list)  # logged since session 19
    for (name, seed), rows in sorted(groups.items()):
        diff = np.array([r["J"]["critic"] - r["J"]["flat"] for r in rows])
        moved = np.array([r["J"]["actual"] - r["J"]["center"] for r in rows])
        noise = np.array([r["critic"]["noise"] / r["flat"]["noise"] for r in rows])
        length = np.array([r["critic"]["step"] / max(r["flat"]["step"], 1e-300) for r in rows])
        cos = np.array([r["cosine_critic_flat"] for r in rows])
        pooled[name].extend(diff)
        halves[name].extend(r["J"]["actual"] - r["J"]["half"] for r in rows
                            if r.get("capped") and "half" in r["J"])
        print(f"| {name} | {seed} | {len(rows)} | {mean_and_error(diff, 4, signed=True)} | "
              f"{np.median(diff):+.4f} | {(diff > 0).mean():.0%} | {moved.mean():+.4f} | "
              f"{np.median(noise):.2f} | "
              f"{np.median(length):.2f} | {np.median(cos):.3f} | "
              f"{outcomes.get((name, seed), float('nan')):.3f} |")
        gate_rows = [r for r in rows if r.get("held_out_r2") is not None]
        if gate_rows:  # what --abs.weight-gate held-out would have stepped to, per step
            gate = np.array([r["J"]["flat"] - r["J"]["critic"] for r in gate_rows
                             if r["held_out_r2"] <= 0])
            gated[name].extend(gate)
            print(f"|  | gate | {len(gate)} of {len(gate_rows)} steps gated (held-out R² ≤ 0): "
                  f"J(flat) − J(critic) there {gate.mean() if len(gate) else float('nan'):+.4f} |")
    for name, values in sorted(gated.items()):
        g, n = np.array(values), len(pooled[name])
        p = signed_rank_p(g)
        print(f"\n{name}, gate: over {len(g)} gated steps J(flat) − J(critic) = "
              f"{mean_and_error(g, 4, signed=True)}, i.e. "
              f"{g.sum() / n:+.5f} per step of all {n}; Wilcoxon p = {p:.2g}")
    for name, values in sorted(halves.items()):
        if not values:  # no capped step, or a file from before session 19
            continue
        h = np.array(values)
        print(f"\n{name}, capped steps: J(run's step) − J(half of it) = "
              f"{mean_and_error(h, 4, signed=True)} over {len(h)} capped steps; "
              f"the whole step better in {(h > 0).mean():.0%}, worse in {(h < 0).mean():.0%}")
    anchored_table(groups)
    for name, values in sorted(pooled.items()):
        d = np.array(values)
        p = signed_rank_p(d)
        print(f"\n{name}, pooled: J(critic) − J(flat) = "
              f"{mean_and_error(d, 4, signed=True)} (median {np.median(d):+.4f}) over {len(d)} "
              f"steps; critic better in {(d > 0).mean():.0%}, worse in {(d < 0).mean():.0%}; "
              f"Wilcoxon signed-rank p = {p:.2g}")


def anchored_table(groups: dict[tuple[str, int], list[dict]]) -> None:
    """The fitted offset against the paper's anchor, on the runs that logged the offset arms: per
    seed, J(critic) − J(anchored) and J(flat_offset) − J(flat), and the run's own (offset)
    refits' output scale, noise and step length relative to the anchored ones."""
    rows_by_run = {key: [r for r in rows if "anchored" in r] for key, rows in groups.items()}
    if not any(rows_by_run.values()):
        return
    print("\n| run | seed | steps | J(offset) − J(anchored), critics | the same, flat | "
          "outputscale offset / anchored | noise offset / anchored | step length offset / "
          "anchored | cosine offset, anchored | steps capped: offset / anchored |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    pooled: dict[str, list[float]] = defaultdict(list)
    for (name, seed), rows in sorted(rows_by_run.items()):
        if not rows:
            continue
        critic = np.array([r["J"]["critic"] - r["J"]["anchored"] for r in rows])
        flat = np.array([r["J"]["flat_offset"] - r["J"]["flat"] for r in rows
                         if "flat_offset" in r["J"]])  # not logged on session 24's first run
        pooled[name].extend(critic)

        def ratio(field: str, a: str = "critic", b: str = "anchored",
                  rows: list[dict] = rows) -> float:
            return float(np.median([r[a][field] / max(r[b][field], 1e-300) for r in rows]))

        print(f"| {name} | {seed} | {len(rows)} | {mean_and_error(critic, 4, signed=True)} | "
              f"{mean_and_error(flat, 4, signed=True) if len(flat) else '–'} | "
              f"{ratio('outputscale'):.2f} | "
              f"{ratio('noise'):.2f} | {ratio('step'):.2f} | "
              f"{np.median([r['cosine_critic_anchored'] for r in rows]):.3f} | "
              f"{np.mean([r['critic']['capped'] for r in rows]):.0%} / "
              f"{np.mean([r['anchored']['capped'] for r in rows]):.0%} |")
    for name, values in sorted(pooled.items()):
        d = np.array(values)
        p = signed_rank_p(d)
        print(f"\n{name}, pooled: J(offset) − J(anchored) = {mean_and_error(d, 4, signed=True)} "
              f"over {len(d)} steps; Wilcoxon p = {p:.2g}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--method", default="abs")
    p.add_argument("--task", default="swimmer")
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--rollouts", type=int, default=10,
                   help="common-seed episodes per measured policy and iteration")
    p.add_argument("--out", type=Path, help="JSON lines, appended per iteration")
    p.add_argument("--summary", type=Path, nargs="+", help="summarize these files and stop")
    p.add_argument("options", nargs="*", help="after --: `bps run` options over the method's "
                   "preset, e.g. -- --bo.queries 4 --bo.window 15")
    args = p.parse_args()
    if args.summary:
        summarize(args.summary)
        return
    if args.out is None:
        p.error("--out is required to run")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    for seed in args.seeds:
        run_seed(args.method, args.task, seed, args.episodes, args.rollouts, args.out,
                 args.options)
    summarize([args.out])


if __name__ == "__main__":
    main()
