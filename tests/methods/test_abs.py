"""ABS's own pieces: the capped step, the new-center reset, and the behaviour modes."""

import dataclasses

import numpy as np
import pytest
import torch

from bps.envs.make import inspect_env
from bps.gp import GradientGP, Hyperparameters, ZeroMean
from bps.methods.registry import get_method
from tests.run.tiny import tiny_config


def build(method="abs", tmp_path=None):
    config = tiny_config(method, tmp_path)
    return get_method(method).build(config, inspect_env(config.env), 0)


@pytest.mark.parametrize("mode,changes", [("abs", True), ("abs-released", False)])
def test_worst_critic_is_reinitialized_only_in_paper_mode(mode, changes):
    m = build(mode)
    m.r2 = np.array([0.3, -0.5, 0.1, 0.2, 0.4])
    before = m.ensemble.online.W1.detach().clone()
    m._reset()
    after = m.ensemble.online.W1.detach()
    assert torch.equal(before[[0, 1, 4, 5]], after[[0, 1, 4, 5]])
    assert (not torch.equal(before[2:4], after[2:4])) == changes
    m.r2 = np.array([0.3, 0.5, 0.1, 0.2, 0.4])  # nothing negative: nothing re-initialized
    before = m.ensemble.online.W1.detach().clone()
    m._reset()
    assert torch.equal(before, m.ensemble.online.W1.detach())


def test_step_is_capped_at_the_upper_lengthscale_bound():
    m = build("abs")
    rng = np.random.default_rng(0)
    d = m.theta.shape[0]
    X = 0.01 * rng.standard_normal((6, d))
    gp = GradientGP(X, 50 * X.sum(-1), ZeroMean(), Hyperparameters(np.full(d, 0.05), 1.0, 1e-3, 0.0))
    theta, metrics = m.step(gp, np.zeros(d))
    b = m.config.bo.lengthscale_bounds[1]
    assert metrics["step/capped"] == 1.0
    assert np.mean(np.abs(theta)) == pytest.approx(b)
    expected = gp.ascent(np.zeros(d)).direction
    np.testing.assert_allclose(theta / np.linalg.norm(theta), expected / np.linalg.norm(expected))


@pytest.mark.parametrize("method", ["abs", "abs-released"])
def test_a_run_logs_critic_metrics_and_weighs_critics_by_its_rule(tmp_path, method):
    from bps.run import Runner
    from bps.run.records import read_metrics

    Runner(tiny_config(method, tmp_path / "r", episodes=40)).run()
    rows = read_metrics(tmp_path / "r")
    for key in ("critics/r2_0", "critics/weight_4", "critics/loss", "critics/td_steps",
                "time/critic_training", "critics/test_r2"):
        assert key in rows[1], key
    assert rows[1]["critics/td_steps"] == 20 + 2 * 5  # a new center, then N = 2 queries
    for row in rows:
        r2 = np.array([row[f"critics/r2_{k}"] for k in range(5)])
        weights = np.array([row[f"critics/weight_{k}"] for k in range(5)])
        if method == "abs":  # the paper: w = softmax(R²), temperature 1
            expected = np.exp(r2 - r2.max()) / np.exp(r2 - r2.max()).sum()
        else:  # B4: the released default averages uniformly; B2: nothing is re-initialized
            expected = np.full(5, 0.2)
            assert "critics/reinitialized" not in row
        np.testing.assert_allclose(weights, expected, rtol=1e-6)


def test_step_is_lr_times_the_independent_ascent_direction_capped_at_b():
    from bps.methods.abs import ABS
    from tests.methods import oracle
    from tests.methods.helpers import spec

    config = tiny_config("abs", None)
    theta = np.array([0.01, -0.005])
    v, p = oracle.ascent(theta)
    for lr in (1e-6, 1e-2):  # Δ = lr·v* within the cap, then beyond it
        method = ABS(config.replace(abs=dataclasses.replace(config.abs, step_lr=lr)), spec(), 0)
        stepped, metrics = method.step(oracle.small_gp(), theta)
        delta, b = lr * v, config.bo.lengthscale_bounds[1]
        capped = np.mean(np.abs(delta)) > b
        expected = theta + (delta * b / np.mean(np.abs(delta)) if capped else delta)
        np.testing.assert_allclose(stepped, expected, rtol=1e-8)
        assert metrics["step/capped"] == float(capped) and metrics["ascent/probability"] == pytest.approx(p)
        assert capped == (lr == 1e-2), np.mean(np.abs(delta))
