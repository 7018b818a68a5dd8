"""Re-evaluation schedules against the paper's (every candidate), on the same runs.

    python benchmarks/reevaluation_schedules.py --method mpd --task hopper --seeds 0 1 2 \
        --episodes 400 -- --bo.gp-query-fit warm

The re-evaluation does not feed learning, so one run with every candidate re-evaluated holds
what any schedule would have measured: each iteration's learning estimates and every
candidate's fresh returns. This replays `select_candidates` on them and reports how often each
schedule's best-so-far curve differs from the paper's, by how much, and the episodes it saves.
"""

from __future__ import annotations

import argparse
import dataclasses
import tempfile
from pathlib import Path

import numpy as np
import tyro

from bps.configure import make_config
from bps.run.reevaluation import Estimate, Schedule, select_candidates
from bps.run.runner import Runner

SCHEDULES: list[tuple[str, Schedule, float]] = [
    ("promising 0.10", "promising", 0.10), ("promising 0.25", "promising", 0.25),
    ("promising 0.50", "promising", 0.50), ("centers", "centers", 0.0)]


class Recording(Runner):
    """Keeps, per iteration, the queries' learning estimates and every candidate's fresh means."""

    log: list[tuple[list[Estimate], list[Estimate]]]
    waiting: list[list[Estimate]]  # the learning estimates of the iteration in flight

    def _close_iteration(self, evaluator, writer, iteration, metrics, start):  # type: ignore[no-untyped-def]
        estimates = list(self.state.estimates)
        super()._close_iteration(evaluator, writer, iteration, metrics, start)
        self.waiting.append(estimates)

    def _finish_closing(self, writer, last=False):  # type: ignore[no-untyped-def]
        if self.state.closing is not None:
            assert self._pending is not None
            fresh = [Estimate.of(g) for g in self._pending.result()]  # memoized for the runner
            self.log.append((self.waiting.pop(0), fresh))
        super()._finish_closing(writer, last)


def replay(log: list, schedule: Schedule, margin: float) -> tuple[np.ndarray, np.ndarray, int]:
    """Best-so-far return and objective per iteration under `schedule`, and episodes played."""
    best_r = best_o = -np.inf
    curve_r, curve_o, played = [], [], 0
    for estimates, fresh in log:
        chosen = [0] + [i + 1 for i in select_candidates(schedule, estimates, best_r, best_o,
                                                         margin)]
        best_r = max(best_r, max(fresh[i].ret for i in chosen))
        best_o = max(best_o, max(fresh[i].objective for i in chosen))
        curve_r.append(best_r)
        curve_o.append(best_o)
        played += len(chosen)
    return np.array(curve_r), np.array(curve_o), played


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--method", default="mpd")
    parser.add_argument("--task", default="hopper")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0])
    parser.add_argument("--episodes", type=int, default=400)
    parser.add_argument("options", nargs="*", help="options for every run, after --")
    args = parser.parse_args()
    rows = []
    for seed in args.seeds:
        config = make_config(args.method, args.task, seed=seed, episodes=args.episodes)
        config = tyro.cli(type(config), default=config, args=args.options)
        with tempfile.TemporaryDirectory() as out:
            run = dataclasses.replace(config.run, out=Path(out) / "run", eval_candidates="all")
            runner = Recording(config.replace(run=run))
            runner.log, runner.waiting = [], []
            runner.run()
        ref_r, ref_o, ref_played = replay(runner.log, "all", 0.0)
        for name, schedule, margin in SCHEDULES:
            r, o, played = replay(runner.log, schedule, margin)
            rows.append((name, seed, np.mean(r != ref_r), np.max(np.abs(r - ref_r) / np.abs(ref_r)),
                         np.mean(o != ref_o), np.max(np.abs(o - ref_o) / np.abs(ref_o)),
                         r[-1] == ref_r[-1] and o[-1] == ref_o[-1], played / ref_played))
    print(f"`{args.method} {args.task}`, {args.episodes} episodes, seeds {args.seeds} "
          f"{' '.join(args.options)}\n")
    print("| schedule | seed | iterations whose best return differs | max relative gap | "
          "… best objective differs | max relative gap | same final bests | candidates played |")
    print("|---|---|---|---|---|---|---|---|")
    for name, seed, fr, gr, fo, go, same, share in rows:
        print(f"| {name} | {seed} | {fr:.0%} | {gr:.3f} | {fo:.0%} | {go:.3f} | "
              f"{'yes' if same else 'no'} | {share:.0%} |")


if __name__ == "__main__":
    main()
