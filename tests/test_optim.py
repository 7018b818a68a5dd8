"""The lockstep multi-start L-BFGS-B against SciPy's own `minimize`, start by start."""

import numpy as np
import pytest
from scipy.optimize import minimize

from bps.errors import NumericalError
from bps.optim import minimize_multistart, one_at_a_time


def rosenbrock(x: np.ndarray) -> tuple[float, np.ndarray]:
    value = float(np.sum(100 * (x[1:] - x[:-1] ** 2) ** 2 + (1 - x[:-1]) ** 2))
    grad = np.zeros_like(x)
    grad[:-1] = -400 * x[:-1] * (x[1:] - x[:-1] ** 2) - 2 * (1 - x[:-1])
    grad[1:] += 200 * (x[1:] - x[:-1] ** 2)
    return value, grad


@pytest.mark.parametrize("max_iter,ftol", [(200, None), (15, None), (200, 1e-6)])
def test_each_start_follows_scipy_minimize_bit_for_bit(max_iter, ftol):
    rng = np.random.default_rng(0)
    lower, upper = np.full(6, -1.5), np.array([2.0, 2.0, 0.5, 2.0, np.inf, 2.0])  # one active
    starts = rng.uniform(-2.5, 2.5, (9, 6))  # some outside the box: both clip them
    ours = minimize_multistart(one_at_a_time(rosenbrock), starts, lower, upper, max_iter, ftol)
    options = {"maxiter": max_iter} | ({"ftol": ftol} if ftol else {})
    theirs = [minimize(rosenbrock, np.clip(x0, lower, upper), jac=True, method="L-BFGS-B",
                       bounds=list(zip(lower, upper, strict=True)), options=options)
              for x0 in starts]
    np.testing.assert_array_equal(ours.values, [r.fun for r in theirs])
    best = min(theirs, key=lambda r: r.fun)
    np.testing.assert_array_equal(ours.x, best.x)
    assert ours.value == best.fun


def test_a_failing_start_is_dropped_and_all_failing_is_an_error():
    def fails_left_of_zero(x):
        if x[0] < 0:
            raise NumericalError("left")
        return float((x[0] - 0.5) ** 2), np.array([2 * (x[0] - 0.5)])

    starts = np.array([[-0.5], [0.9], [-0.1]])
    result = minimize_multistart(one_at_a_time(fails_left_of_zero), starts, np.array([-1.0]),
                                 np.array([1.0]))
    assert np.isinf(result.values[[0, 2]]).all() and result.x == pytest.approx([0.5])
    with pytest.raises(NumericalError, match="All 2 starts"):
        minimize_multistart(one_at_a_time(fails_left_of_zero), starts[[0, 2]], np.array([-1.0]),
                            np.array([1.0]))


def test_a_batch_objective_sees_only_the_starts_still_running():
    sizes = []

    def batch(P):
        sizes.append(len(P))
        return (P**2).sum(1), 2 * P

    starts = np.array([[0.0, 0.0], [1.0, -1.0], [0.3, 0.9]])  # the first is already optimal
    result = minimize_multistart(batch, starts, np.full(2, -2.0), np.full(2, 2.0))
    assert sizes[0] == 3 and min(sizes) < 3 and sizes == sorted(sizes, reverse=True)
    assert result.value == pytest.approx(0.0, abs=1e-12)


def test_pruning_lets_the_best_starts_go_on_exactly_as_alone():
    """The kept starts follow SciPy's `minimize` bit for bit; the cut ones count as failed."""
    from bps.optim import Pruning

    rng = np.random.default_rng(1)
    lower, upper = np.full(5, -2.0), np.full(5, 2.0)
    starts = rng.uniform(-2.0, 2.0, (8, 5))
    seen: dict[int, float] = {}  # the lowest value each start has seen after 3 evaluations
    full = [minimize(rosenbrock, x0, jac=True, method="L-BFGS-B",
                     bounds=list(zip(lower, upper, strict=True))) for x0 in starts]
    for i, x0 in enumerate(starts):
        values = []
        minimize(lambda x, v=values: (v.append(rosenbrock(x)[0]), rosenbrock(x))[1], x0, jac=True,
                 method="L-BFGS-B", bounds=list(zip(lower, upper, strict=True)),
                 options={"maxfun": 3})
        seen[i] = min(values[:3])  # minimize may evaluate a little past maxfun
    kept = sorted(seen, key=seen.get)[:2]
    ours = minimize_multistart(one_at_a_time(rosenbrock), starts, lower, upper,
                               pruning=Pruning(rounds=3, keep=2))
    for i in range(len(starts)):
        if i in kept:
            assert ours.values[i] == full[i].fun
        else:
            assert np.isinf(ours.values[i])


def test_without_the_private_driver_every_start_runs_through_minimize(monkeypatch):
    """The fallback for a SciPy whose private L-BFGS-B changed gives the lockstep's results."""
    import bps.optim as optim

    assert optim.lockstep_available()  # the pinned SciPy passes the probe
    rng = np.random.default_rng(2)
    lower, upper = np.full(4, -1.5), np.full(4, 2.0)
    starts = rng.uniform(-2.0, 2.0, (5, 4))
    lockstep = minimize_multistart(one_at_a_time(rosenbrock), starts, lower, upper, ftol=1e-6)
    monkeypatch.setattr(optim, "lockstep_available", lambda: False)
    fallback = minimize_multistart(one_at_a_time(rosenbrock), starts, lower, upper, ftol=1e-6)
    np.testing.assert_array_equal(fallback.values, lockstep.values)
    np.testing.assert_array_equal(fallback.x, lockstep.x)
