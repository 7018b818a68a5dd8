"""Multi-start box-constrained L-BFGS-B (SciPy's), all starts in lockstep; keep the best.

Used for both the GP's marginal likelihood and the acquisition. Each start is its own L-BFGS-B
run, exactly as `scipy.optimize.minimize(method="L-BFGS-B")` would make it, but the runs advance
together through SciPy's reverse-communication routine `setulb`: whenever some runs need the
objective, it is called once on all of their points. A batch objective (e.g. 32 Cholesky
factorizations in one call) then costs far less than 32 calls, and the per-call overhead of
`minimize` is gone (BENCHMARKS.md, "Lockstep multi-start"). With the same evaluations the
iterates are those of `minimize`, bit for bit (tested).

Objectives take a batch of points (`q x p`) and return values (`q`) and gradients (`q x p`)
in numpy; a NaN value marks a point where the objective failed numerically, and its start is
dropped. `one_at_a_time` turns a single-point objective into a batch objective.

`setulb` is SciPy's private interface. The lockstep driver is used only with the SciPy
releases it was tested on (`TESTED_SCIPY`) and after a probe matches `minimize` on a small
problem; otherwise every start runs through the public `scipy.optimize.minimize`, with the
same results at the old per-call cost (and without pruning), and a warning says so.
"""

from __future__ import annotations

import functools
import logging
from collections.abc import Callable
from typing import Any, NamedTuple

import numpy as np
import scipy
from scipy.optimize import minimize
from threadpoolctl import threadpool_limits

try:  # the reverse-communication core of SciPy's L-BFGS-B (private)
    from scipy.optimize import _lbfgsb
except ImportError:  # pragma: no cover - a SciPy that moved it
    _lbfgsb = None

from bps.errors import NumericalError

Objective = Callable[[np.ndarray], tuple[float, np.ndarray]]
BatchObjective = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]

log = logging.getLogger(__name__)

TESTED_SCIPY = ("1.17.",)
"""SciPy releases whose private `setulb` the lockstep driver was written and tested against."""

SCIPY_FTOL = 2.2204460492503131e-09
"""SciPy's default relative tolerance on f for L-BFGS-B."""


class Pruning(NamedTuple):
    """After `rounds` objective calls, let only the `keep` running starts with the lowest values
    so far go on (successive halving in one cut): the others have spent little and rarely win.
    Starts that already ended keep their results."""

    rounds: int
    keep: int


class MultistartResult(NamedTuple):
    """`x` (`p`) and `value` of the best start; `values` (`r`) of every start (inf: failed)."""

    x: np.ndarray
    value: float
    values: np.ndarray


def one_at_a_time(f: Objective) -> BatchObjective:
    """A batch objective that calls `f` on each point; a NumericalError gives a NaN value."""

    def batch(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, grads = np.full(len(points), np.nan), np.zeros_like(points)
        for i, x in enumerate(points):
            try:
                values[i], grads[i] = f(x)
            except NumericalError:
                pass
        return values, grads

    return batch


def minimize_multistart(f: BatchObjective, starts: np.ndarray, lower: np.ndarray,
                        upper: np.ndarray, max_iter: int = 200,
                        ftol: float | None = None,
                        pruning: Pruning | None = None) -> MultistartResult:
    """Minimize from each row of `starts` (`r x p`) within [lower, upper]; keep the best.

    `ftol` is L-BFGS-B's relative tolerance on f (SciPy's default when None). With `pruning`,
    the starts it drops count as failed (value inf).

    BLAS runs single-threaded here: at these sizes (n ≤ 75, d ≤ 216) threads cost up to 30×
    (measured in BENCHMARKS.md).
    """
    if not lockstep_available():
        return _one_start_at_a_time(f, starts, lower, upper, max_iter, ftol)
    return _lockstep(f, starts, lower, upper, max_iter, SCIPY_FTOL if ftol is None else ftol,
                     pruning)


def _lockstep(f: BatchObjective, starts: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              max_iter: int, ftol: float, pruning: Pruning | None) -> MultistartResult:
    with threadpool_limits(limits=1, user_api="blas"):
        runs = [_Run(x0, lower, upper, max_iter, ftol)
                for x0 in np.clip(starts, lower, upper)]
        active, rounds = runs, 0
        while active:
            points = np.stack([run.x for run in active])
            values, grads = f(points)
            for run, value, grad in zip(active, values, grads, strict=True):
                run.receive(float(value), grad)
            active = [run for run in active if run.advance()]
            rounds += 1
            if pruning is not None and rounds == pruning.rounds:
                for run in sorted(active, key=lambda run: run.lowest)[pruning.keep:]:
                    run.ok = False  # its x has moved past its last value: not a result
                active = [run for run in active if run.ok]
    values = np.array([run.f if run.ok and np.isfinite(run.f) else np.inf for run in runs])
    if not np.isfinite(values).any():
        raise NumericalError(f"All {len(starts)} starts of L-BFGS-B failed numerically.")
    best = len(values) - 1 - int(np.argmin(values[::-1]))  # the last of equal bests, as before
    return MultistartResult(runs[best].x.copy(), float(values[best]), values)


@functools.cache
def lockstep_available() -> bool:
    """The lockstep driver runs on this SciPy: a tested release, and a probe agrees with
    `minimize` bit for bit."""
    if _lbfgsb is None or not scipy.__version__.startswith(TESTED_SCIPY):
        log.warning("SciPy %s is not one the lockstep L-BFGS-B was tested on; using "
                    "scipy.optimize.minimize start by start (same results, slower)",
                    scipy.__version__)
        return False
    try:
        def quadratic(P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            return ((P - 0.3) ** 4).sum(1), 4 * (P - 0.3) ** 3

        start = np.array([[0.9, -0.4]])
        bounds = np.full(2, -1.0), np.full(2, 0.5)
        ours = _lockstep(quadratic, start, *bounds, 200, SCIPY_FTOL, None)
        theirs = minimize(lambda x: tuple(a[0] for a in quadratic(x[None])), start[0], jac=True,
                          method="L-BFGS-B", bounds=list(zip(*bounds, strict=True)))
        agree = bool(np.array_equal(ours.x, theirs.x))
    except Exception:  # any change of the private interface
        agree = False
    if not agree:
        log.warning("SciPy's private L-BFGS-B interface changed; using scipy.optimize.minimize "
                    "start by start (same results, slower)")
    return agree


def _one_start_at_a_time(f: BatchObjective, starts: np.ndarray, lower: np.ndarray,
                         upper: np.ndarray, max_iter: int,
                         ftol: float | None) -> MultistartResult:
    """The fallback: each start through the public `minimize` (no pruning)."""
    def single(x: np.ndarray) -> tuple[float, np.ndarray]:
        values, grads = f(x[None, :])
        if np.isnan(values[0]):
            raise NumericalError("the objective failed")
        return float(values[0]), grads[0]

    bounds = [(None if np.isinf(lo) else lo, None if np.isinf(hi) else hi)
              for lo, hi in zip(lower, upper, strict=True)]
    options: dict[str, Any] = {"maxiter": max_iter, "ftol": SCIPY_FTOL if ftol is None else ftol}
    values, xs = [], []
    with threadpool_limits(limits=1, user_api="blas"):
        for x0 in np.clip(starts, lower, upper):
            try:
                result = minimize(single, x0, jac=True, method="L-BFGS-B", bounds=bounds,
                                  options=options)
                values.append(float(result.fun) if np.isfinite(result.fun) else np.inf)
                xs.append(result.x)
            except NumericalError:
                values.append(np.inf)
                xs.append(x0)
    out = np.array(values)
    if not np.isfinite(out).any():
        raise NumericalError(f"All {len(starts)} starts of L-BFGS-B failed numerically.")
    best = len(out) - 1 - int(np.argmin(out[::-1]))
    return MultistartResult(np.array(xs[best]), float(out[best]), out)


class _Run:
    """One L-BFGS-B run driven through `setulb`, as SciPy's `_minimize_lbfgsb` drives it."""

    CORRECTIONS, GTOL, MAX_LINE_SEARCH = 10, 1e-5, 20  # SciPy's defaults
    NEEDS_EVALUATION, NEW_ITERATE, STOP = 3, 1, 5  # setulb task codes

    def __init__(self, x0: np.ndarray, lower: np.ndarray, upper: np.ndarray, max_iter: int,
                 ftol: float) -> None:
        n, m = x0.shape[0], self.CORRECTIONS
        self.x = np.array(x0, dtype=np.float64)
        self.lower, self.upper = np.where(np.isinf(lower), 0.0, lower), np.where(
            np.isinf(upper), 0.0, upper)
        # 0: unbounded, 1: lower only, 2: both, 3: upper only
        self.nbd = np.array([[0, 3], [1, 2]], np.int32)[np.isfinite(lower).astype(int),
                                                        np.isfinite(upper).astype(int)]
        self.factr, self.max_iter = ftol / np.finfo(float).eps, max_iter
        self.f, self.g = 0.0, np.zeros(n)
        self.wa = np.zeros(2 * m * n + 5 * n + 11 * m * m + 8 * m)
        self.iwa = np.zeros(3 * n, np.int32)
        self.task, self.ln_task = np.zeros(2, np.int32), np.zeros(2, np.int32)
        self.lsave, self.isave = np.zeros(4, np.int32), np.zeros(44, np.int32)
        self.dsave = np.zeros(29)
        self.iterations, self.ok = 0, True
        self.lowest = np.inf  # the lowest value this run has seen
        self._setulb()  # START: asks for f and g at x0

    def _setulb(self) -> None:
        _lbfgsb.setulb(self.CORRECTIONS, self.x, self.lower, self.upper, self.nbd, self.f,
                       self.g, self.factr, self.GTOL, self.wa, self.iwa, self.task, self.lsave,
                       self.isave, self.dsave, self.MAX_LINE_SEARCH, self.ln_task)

    def receive(self, value: float, grad: np.ndarray) -> None:
        """The objective at `self.x`; NaN: it failed, and the run stops."""
        if np.isnan(value):
            self.ok = False
        elif value < self.lowest:
            self.lowest = value
        self.f, self.g = value, np.array(grad, dtype=np.float64)

    def advance(self) -> bool:
        """Step `setulb` until it needs the objective again (True) or the run ends (False)."""
        if not self.ok:
            return False
        while True:
            self._setulb()
            if self.task[0] == self.NEEDS_EVALUATION:
                return True
            if self.task[0] != self.NEW_ITERATE:
                return False
            self.iterations += 1
            if self.iterations >= self.max_iter:
                self.task[:] = self.STOP, 504
