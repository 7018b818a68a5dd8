"""What the window R² of a fitted aggregate scores by chance: critics that know nothing.

The aggregate's weights (and offset) are fitted to the window they are scored on, so its
in-sample `critics/r2_aggregate` is above 0 even when the critics carry no information. This
draws windows of n pure-noise scores and K critics whose predictions are independent noise, fits
them with the run's rule, and prints the median in-sample and leave-one-out R²: the level that a
run's medians must beat before they say anything about the critics.

    python benchmarks/r2_chance.py --n 39 51 --critics 5 --trials 300
"""

from __future__ import annotations

import argparse
import typing

import numpy as np

from bps.config import Aggregation
from bps.critics.validation import aggregated, fitted_aggregate, held_out_r_squared, r_squared


def chance(n: int, critics: int, trials: int, rule: Aggregation, fit_offset: bool,
           seed: int) -> tuple[float, float]:
    """Median in-sample and held-out R² of `rule` on `trials` windows of noise."""
    rng = np.random.default_rng(seed)
    inside, held = [], []
    for _ in range(trials):
        y, predictions = rng.standard_normal(n), rng.standard_normal((critics, n))
        w, b = fitted_aggregate(y, predictions, 0.0, rule, fit_offset)
        inside.append(r_squared(y, aggregated(w, predictions, 0.0, rule, b)[None])[0])
        held.append(held_out_r_squared(y, predictions, 0.0, rule, fit_offset))
    return float(np.median(inside)), float(np.median(held))


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--n", type=int, nargs="+", default=[39, 51], help="window sizes (Swimmer 39, Hopper 51)")
    p.add_argument("--critics", type=int, default=5)
    p.add_argument("--trials", type=int, default=300)
    p.add_argument("--rule", default="stacked", choices=typing.get_args(Aggregation))
    p.add_argument("--no-offset", action="store_true", help="without the fitted offset")
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    print("| window | critics | rule | offset | median in-sample R² | median held-out R² |")
    print("|---|---|---|---|---|---|")
    for n in a.n:
        inside, held = chance(n, a.critics, a.trials, a.rule, not a.no_offset, a.seed)
        print(f"| {n} | {a.critics} | {a.rule} | {'no' if a.no_offset else 'fitted'} | "
              f"{inside:.3f} | {held:.3f} |")


if __name__ == "__main__":
    main()
