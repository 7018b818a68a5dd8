"""Take-back (--bo.take-back κ, not the paper): a center that fell too far is not kept.

A center whose measured objective fell more than κ standard errors below the last kept center's
is given up, and the iteration goes on from the kept center, at most `limit` times in a row.
With `recheck` the kept center is played again first, and the fallen one is judged against that
fresh measurement (under the current normalizer) instead of the kept center's old one.

The kept center is always the one the iteration goes on from (with κ = 0, every center is
kept); a method keeps with each center what it builds on it (`Center.extra`: ABS's center
data).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from bps.state import State, array, check_keys, instance

Metrics = dict[str, float]


@dataclass(frozen=True, eq=False)
class Center:
    """A measured center: θ (`d`), its mean objective over E rollouts, and what the method
    keeps with it (`extra`; None for MPD and GIBO)."""

    theta: np.ndarray
    objective: float
    extra: Any = None


class Verdict(NamedTuple):
    """A judgement: the θ the iteration goes on from (None: the center it stands at), whether
    the kept center is to be played again before the fallen one is judged for good, and the
    metrics to log."""

    theta: np.ndarray | None
    recheck: bool
    metrics: Metrics


class TakeBack:
    """The kept center, the fallen one waiting for a recheck, and the take-backs in a row."""

    def __init__(self, kappa: float, recheck: bool, limit: int) -> None:
        self.kappa, self.recheck, self.limit = kappa, recheck, limit
        self.kept: Center | None = None
        self.fallen: Center | None = None  # waits for the kept center's recheck
        self.in_a_row = 0  # the last centers that fell and were given up

    @property
    def taken_back(self) -> bool:
        """The center just measured fell and the iteration goes on from the last kept one (a
        kept center resets the count of take-backs in a row); with a recheck pending, only
        provisionally, until `judge_fallen`."""
        return self.in_a_row > 0

    def judge_center(self, center: Center, error: float) -> Verdict:
        """Keep the center just measured, or go back to the last kept one if it fell more than
        κ standard errors (`error`: a fall's, σ̂·√(2/E)) below it and fewer than `limit`
        centers in a row were given up. With `recheck`, going back waits for a fresh
        measurement of the kept center (`judge_fallen`); until then the iteration stands at
        the kept center."""
        kept, metrics = self.kept, {}
        if self.kappa > 0 and kept is not None:
            fall = (kept.objective - center.objective) / error
            metrics["center/fall"] = float(fall)
            if fall > self.kappa and self.in_a_row < self.limit:
                if self.recheck:
                    self.fallen = _copy(center)
                self.in_a_row += 1
                metrics["center/taken_back"] = 1.0
                return Verdict(kept.theta.copy(), self.recheck, metrics)
            metrics["center/taken_back"] = 0.0
        self._keep(center)
        return Verdict(None, False, metrics)

    def judge_fallen(self, kept_again: Center, error: float) -> Verdict:
        """The kept center measured again (`kept_again`) is the bar the fallen center is judged
        against; it stays given up only if it fell more than κ standard errors below that too."""
        assert self.fallen is not None and self.kept is not None, "a recheck has a fall"
        fallen, self.fallen = self.fallen, None
        self.kept = Center(self.kept.theta, kept_again.objective, kept_again.extra)
        fall = (kept_again.objective - fallen.objective) / error
        metrics = {"center/fall_rechecked": float(fall)}
        if fall > self.kappa:
            return Verdict(None, False, metrics)
        metrics["center/taken_back"] = 0.0
        self._keep(fallen)
        return Verdict(fallen.theta, False, metrics)

    def _keep(self, center: Center) -> None:
        self.kept, self.in_a_row = _copy(center), 0

    # --- state -------------------------------------------------------------------------
    def state_dict(self) -> State:
        return {"kept": self.kept, "fallen": self.fallen, "in_a_row": self.in_a_row}

    def load_state_dict(self, state: Any, dim: int, extra: Callable[[Any, str], Any]) -> None:
        """Restore `state_dict`'s state, each center's θ of `dim` numbers and its `extra`
        checked by `extra(value, owner)` (which returns it or raises CheckpointError)."""
        state = check_keys(state, ("kept", "fallen", "in_a_row"), "take_back")
        self.kept = _center(state["kept"], dim, extra, "take_back.kept")
        self.fallen = _center(state["fallen"], dim, extra, "take_back.fallen")
        self.in_a_row = instance(state["in_a_row"], int, "take_back.in_a_row")


def _copy(center: Center) -> Center:
    """`center` with a θ of its own (the method's θ moves on)."""
    return Center(center.theta.copy(), center.objective, center.extra)


def _center(value: Any, dim: int, extra: Callable[[Any, str], Any], owner: str) -> Center | None:
    if value is None:
        return None
    instance(value, Center, owner)
    array(value.theta, (dim,), f"{owner}.theta")
    instance(value.objective, float, f"{owner}.objective")
    extra(value.extra, f"{owner}.extra")
    return value
