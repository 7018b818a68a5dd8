"""The shared local-BO iteration: which fits are multi-start and which are warm refits."""

import dataclasses

import numpy as np
import pytest

import bps.gp.model as gp_model
from bps.gp.fit import (
    HyperparameterBounds,
    fit_hyperparameters,
    negative_log_likelihood,
)
from bps.run import Runner
from bps.run.records import read_metrics
from tests.run.tiny import tiny_config


def _record_fits(monkeypatch):
    calls = []

    def spy(X, residual, bounds, restarts, rng, warm_start=None):
        calls.append((len(X), restarts, warm_start))
        return fit_hyperparameters(X, residual, bounds, restarts, rng, warm_start)

    monkeypatch.setattr(gp_model, "fit_hyperparameters", spy)
    return calls


def test_warm_query_fits_start_only_from_the_previous_optimum(tmp_path, monkeypatch):
    config = tiny_config("mpd", tmp_path / "r", episodes=30)
    config = config.replace(bo=dataclasses.replace(config.bo, gp_query_fit="warm",
                                                   gp_warm_start=False))
    calls = _record_fits(monkeypatch)
    Runner(config).run()
    queries, restarts = config.bo.queries, config.bo.gp_restarts
    # iteration 0: the design's fit; then per iteration: the center's fit, then one per query
    assert calls[0][1] == restarts and calls[0][2] is None
    for i in range(1, len(calls)):
        if (i - 1) % (queries + 1) == 0:  # a new center
            assert calls[i][1] == restarts and calls[i][2] is None
        else:
            assert calls[i][1] == 0 and calls[i][2] is not None


@pytest.mark.parametrize("method", ["mpd", "gibo", "abs-paper"])
def test_the_paper_protocol_refits_every_datum_from_random_starts(tmp_path, monkeypatch, method):
    calls = _record_fits(monkeypatch)
    config = tiny_config(method, tmp_path / "r", episodes=30, protocol="paper")
    Runner(config).run()
    assert calls and all(r == config.bo.gp_restarts and w is None for _, r, w in calls)
    assert config.bo.acquisition_prune_rounds == 0
    rows = [r for r in read_metrics(tmp_path / "r") if "partial" not in r]
    assert [r["eval/candidates"] for r in rows] == (  # every candidate is re-evaluated
        [config.bo.window] + [1 + config.bo.queries] * (len(rows) - 1))


def test_a_warm_refit_descends_from_its_start():
    rng = np.random.default_rng(0)
    X = 0.03 * rng.standard_normal((15, 4))
    y = np.sin(30 * X).sum(1) * 0.1 + 0.01 * rng.standard_normal(15)
    bounds = HyperparameterBounds.from_data((0.005, 0.05), float(y.std()), 0.01, True, 1e-4)
    start = fit_hyperparameters(X, y, bounds, 1, np.random.default_rng(1))
    X2, y2 = np.vstack([X, 0.03 * rng.standard_normal((1, 4))]), np.append(y, 0.02)
    refit = fit_hyperparameters(X2, y2, bounds, 0, np.random.default_rng(2), warm_start=start)
    at_start = negative_log_likelihood(start.pack(), X2, y2)[0]
    at_refit, grad = negative_log_likelihood(refit.pack(), X2, y2)
    assert at_refit < at_start
    lo, hi = bounds.packed(4)  # a box-constrained stationary point: projected gradient ≈ 0
    p = refit.pack()
    projected = np.where((p <= lo + 1e-9) & (grad > 0) | (p >= hi - 1e-9) & (grad < 0), 0.0, grad)
    assert np.abs(projected).max() < 1e-2 * max(1.0, np.abs(grad).max())


def test_a_counterfactual_window_fit_leaves_the_run_unchanged(tmp_path, monkeypatch):
    """fit_window with another prior mean and a generator of its own (as
    benchmarks/step_counterfactual.py asks at every step) changes nothing in the run."""
    from bps.gp.means import ConstantMean
    from bps.methods.abs import ABS

    plain = tiny_config("abs", tmp_path / "plain", episodes=30)
    Runner(plain).run()
    original, refits = ABS.step, []

    def step(self, gp, theta):
        flat = self.fit_window(ConstantMean(), 2, gp.hypers, np.random.default_rng(5))
        own = self.fit_window(gp.mean, 0, gp.hypers, np.random.default_rng(5))
        refits.append((flat, own, gp))
        original(self, flat, theta)
        return original(self, gp, theta)

    monkeypatch.setattr(ABS, "step", step)
    Runner(plain.replace(run=dataclasses.replace(plain.run, out=tmp_path / "spied"))).run()
    assert refits
    for flat, own, gp in refits:  # the same window; a warm refit from the run's own optimum
        np.testing.assert_array_equal(flat.X, gp.X)
        assert (negative_log_likelihood(own.hypers.pack(), gp.X, gp.residual + gp.hypers.constant)[0]
                <= negative_log_likelihood(gp.hypers.pack(), gp.X,
                                           gp.residual + gp.hypers.constant)[0] + 1e-9)
    drop = ("time/", "eval/seconds")
    rows = [[{k: v for k, v in r.items() if not k.startswith(drop)} for r in read_metrics(d)]
            for d in (tmp_path / "plain", tmp_path / "spied")]
    assert rows[0] == rows[1]
