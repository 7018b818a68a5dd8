"""Held-out R² of three ways to weigh the critics, on run checkpoints (issue 14, item 4).

    python benchmarks/weights_held_out.py CHECKPOINT.zip ...   # e.g. every iteration's checkpoint

On each checkpoint's window (each policy predicted on its own states, as ABS scores its
critics), the leave-one-out R² of the prior mean m_θ with weights fitted on the other points:
- stacked: one non-negative weight per critic (today's `abs`, `critic_weights`);
- shared: one non-negative scale of the critics' mean advantage (fewer parameters to fit);
- flat: no critic, m_θ = Ĵ(θ) (`--abs.aggregation flat`).
Prints the medians over the checkpoints given, and how often shared beats stacked.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

from bps.critics.validation import held_out_r_squared, r_squared
from critic_quality import load  # the ABS method of a checkpoint
from r2_ceiling import window_predictions

Fit = Callable[[np.ndarray, np.ndarray, float, np.ndarray], float]


def leave_one_out(y: np.ndarray, predictions: np.ndarray, J: float, fit: Fit) -> float:
    """R² of each point predicted by `fit(y_rest, predictions_rest, J, predictions_i)`."""
    held = np.empty(len(y))
    for i in range(len(y)):
        rest = np.arange(len(y)) != i
        held[i] = fit(y[rest], predictions[:, rest], J, predictions[:, i])
    return float(r_squared(y, held[None])[0])


def shared(y: np.ndarray, predictions: np.ndarray, J: float, point: np.ndarray) -> float:
    a = predictions.mean(0) - J
    scale = max(0.0, float(a @ (y - J)) / max(float(a @ a), 1e-300))
    return J + scale * (float(point.mean()) - J)


def flat(y: np.ndarray, predictions: np.ndarray, J: float, point: np.ndarray) -> float:
    return J


def main() -> None:
    torch.set_num_threads(1)
    scores = []
    for path in map(Path, sys.argv[1:]):
        m = load(path)
        W = m.config.bo.window
        X, y = np.stack(m.X[-W:]), np.array(m.y[-W:])
        if len(y) < 5:
            continue
        P = window_predictions(m, X, W, None)
        scores.append((held_out_r_squared(y, P, m.center_return, "stacked"),
                       leave_one_out(y, P, m.center_return, shared),
                       leave_one_out(y, P, m.center_return, flat)))
    s = np.array(scores)
    stacked, shared_scale, none = np.median(s, 0)
    print(f"{len(s)} checkpoints; median held-out R²: stacked {stacked:.3f}, shared scale "
          f"{shared_scale:.3f}, flat {none:.3f}; shared beats stacked on "
          f"{int((s[:, 1] > s[:, 0]).sum())} of {len(s)}")


if __name__ == "__main__":
    main()
