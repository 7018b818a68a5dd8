"""ABS's own pieces: the capped step, the new-center reset, and the behaviour modes."""

import dataclasses

import numpy as np
import pytest
import torch

from bps.critics.validation import critic_scores, r_squared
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
    m.scores = np.array([0.3, -0.5, 0.1, 0.2, 0.4])
    before = m.ensemble.online.W1.detach().clone()
    m._reset()
    after = m.ensemble.online.W1.detach()
    assert torch.equal(before[[0, 1, 4, 5, 6, 7, 8, 9]], after[[0, 1, 4, 5, 6, 7, 8, 9]])
    assert (not torch.equal(before[2:4], after[2:4])) == changes
    m.scores = np.array([0.3, 0.5, 0.1, 0.2, 0.4])  # nothing negative: nothing re-initialized
    before = m.ensemble.online.W1.detach().clone()
    m._reset()
    assert torch.equal(before, m.ensemble.online.W1.detach())


@pytest.mark.parametrize("cap", [1.0, 0.4])
def test_step_is_capped_at_the_step_cap_times_the_upper_lengthscale_bound(cap):
    m = build_with(step_cap=cap)
    rng = np.random.default_rng(0)
    d = m.theta.shape[0]
    X = 0.01 * rng.standard_normal((6, d))
    gp = GradientGP(X, 50 * X.sum(-1), ZeroMean(), Hyperparameters(np.full(d, 0.05), 1.0, 1e-3, 0.0))
    theta, metrics = m.step(gp, np.zeros(d))
    b = m.config.bo.lengthscale_bounds[1]
    assert metrics["step/capped"] == 1.0 and metrics["step/mean_abs_uncapped"] > b
    assert np.mean(np.abs(theta)) == pytest.approx(cap * b)
    expected = gp.ascent(np.zeros(d)).direction
    np.testing.assert_allclose(theta / np.linalg.norm(theta), expected / np.linalg.norm(expected))
    # a step below the cap is lr·Σ′⁻¹μ′ itself
    m = build_with(step_cap=10 * metrics["step/mean_abs_uncapped"] / b)
    theta, metrics = m.step(gp, np.zeros(d))
    assert metrics["step/capped"] == 0.0
    np.testing.assert_allclose(theta, m.config.abs.step_lr * expected)


@pytest.mark.parametrize("method", ["abs-paper", "abs-released"])
def test_a_run_logs_critic_metrics_and_weighs_critics_by_its_rule(tmp_path, method):
    from bps.run import Runner
    from bps.run.records import read_metrics

    config = tiny_config(method, tmp_path / "r", episodes=40)
    Runner(config).run()
    rows = read_metrics(tmp_path / "r")
    for key in ("critics/r2_0", "critics/weight_4", "critics/loss", "critics/td_steps",
                "time/critic_training", "critics/test_r2"):
        assert key in rows[1], key
    # iteration 1: a new center, then N = 2 queries, trained after each (abs-released) or all
    # after the last (abs), the same steps either way
    assert rows[1]["critics/td_steps"] == 20 + 2 * 5
    for row in rows:
        r2 = np.array([row[f"critics/r2_{k}"] for k in range(5)])
        weights = np.array([row[f"critics/weight_{k}"] for k in range(5)])
        if method == "abs-paper":  # the paper: w = softmax(R²), temperature 1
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


def build_with(tmp_path=None, **options):
    config = tiny_config("abs", tmp_path)
    config = config.replace(abs=dataclasses.replace(config.abs, **options))
    spec = get_method("abs")
    return spec.build(spec.validate(config), inspect_env(config.env), 0)


def reinitialized(m, scores):
    """The critics that m's reset rule re-initializes at a center, given their scores."""
    m.scores = np.array(scores)
    before = m.ensemble.online.W1.detach().clone()
    m._reset()
    after = m.ensemble.online.W1.detach()
    return [k for k in range(5) if not torch.equal(before[2 * k], after[2 * k])]


def test_reset_count_re_initializes_the_worst_critics_below_zero_up_to_that_many():
    m = build_with(reset_count=2)
    assert reinitialized(m, [0.3, -0.5, -0.2, -0.1, 0.4]) == [1, 2]
    assert reinitialized(m, [0.3, 0.5, -0.2, 0.1, 0.4]) == [2]  # only one below 0
    assert reinitialized(m, [0.3, 0.5, 0.2, 0.1, 0.4]) == []
    m = build_with(reset_count=5)
    assert reinitialized(m, [-0.3, -0.5, -0.2, 0.1, -0.4]) == [0, 1, 2, 4]
    assert reinitialized(m, [-0.3, -0.5, -0.2, -0.1, -0.4]) == [0, 1, 2, 3, 4]  # judged again


def test_paper_reset_judges_the_same_worst_critic_every_time():
    m = build_with()
    for _ in range(3):
        m.scores = np.array([0.3, -0.5, -0.2, 0.2, 0.4])
        before = m.ensemble.online.W1.detach().clone()
        m._reset()
        assert not torch.equal(before[2], m.ensemble.online.W1.detach()[2])


def test_center_returns_are_the_discounted_returns_to_go_bootstrapped_only_if_truncated():
    from bps.critics.targets import CenterReturns
    from bps.envs.rollout import Episode, Transitions
    from bps.policies import Normalizer
    from bps.policies.torch_form import PolicyForm

    rng = np.random.default_rng(0)
    episodes = []
    for T, terminated in ((4, True), (3, False)):
        done = np.zeros(T, bool)
        done[-1] = terminated
        episodes.append(Episode(0.0, 0.0, T, 0.9 ** np.arange(T), Transitions(
            rng.standard_normal((T, 2)), rng.uniform(-2, 2, (T, 1)), rng.random(T),
            rng.standard_normal((T, 2)), done)))
    form = PolicyForm(1, 2, Normalizer.identity(2), "tanh", torch.float64)
    c = CenterReturns.from_episodes(episodes, np.array([-2.0]), np.array([2.0]), 0.9, 5.0, form)
    r0, r1 = episodes[0].transitions.rewards, episodes[1].transitions.rewards
    base = [sum(0.9 ** (s - t) * r0[s] for s in range(t, 4)) / 5 for t in range(4)]
    base += [sum(0.9 ** (s - t) * r1[s] for s in range(t, 3)) / 5 for t in range(3)]
    np.testing.assert_allclose(c.base.numpy(), base, rtol=1e-12)
    np.testing.assert_allclose(c.discount.numpy(), [0, 0, 0, 0, 0.9 ** 3, 0.9 ** 2, 0.9])
    np.testing.assert_allclose(c.boot_obs[4:].numpy(),
                               np.repeat(episodes[1].transitions.next_observations[-1:], 3, 0))
    np.testing.assert_allclose(c.actions[:4].numpy()[:, 0], episodes[0].transitions.actions[:, 0] / 2)


def saved_window(folder):
    """A finished run's ABS, its window's scores and each critic's predictions of them (`K x n`),
    redone from the advantages it kept."""
    from bps.run.checkpoint import load_checkpoint

    m = load_checkpoint(folder).method
    return (m, *m.window_scores())


@pytest.mark.parametrize("options", [
    {"minibatch_indices": "torch", "center_return_fraction": 0.25, "recent_fraction": 0.25},
    {"minibatch_indices": "torch", "recent_fraction": 1.0, "recent_rows": "window"},
    {"validation_states": 8, "reset_count": 2, "tau": 1.0, "target_every": 5},
    {"aggregation": "stacked"},
    {"aggregation": "flat"},
    {"aggregation": "stacked", "mean_offset": "fitted"},
    {"aggregation": "softmax", "critic_score": "affine"},
    {"aggregation": "stacked", "mean_offset": "fitted", "critic_score": "offset"},
])
def test_critic_options_run_and_repeat_with_one_seed(tmp_path, options):
    from bps.run import Runner
    from bps.run.records import read_metrics
    from tests.run.tiny import strip_times

    rows = []
    for name in ("a", "b"):
        config = tiny_config("abs", tmp_path / name, episodes=30, weight_gate="off")  # never gated
        Runner(config.replace(abs=dataclasses.replace(config.abs, **options))).run()
        rows.append(strip_times(read_metrics(tmp_path / name)))
    assert rows[0] == rows[1]
    assert np.isfinite(rows[0][1]["critics/r2_aggregate"])
    scored = [r for r in rows[0] if "critics/r2_0" in r]
    for r in scored:  # the paper's validation R²: the best single critic's
        assert r["critics/r2_best"] == max(r[f"critics/r2_{k}"] for k in range(5))
    if options.get("aggregation") == "stacked":
        weights = np.array([rows[0][1][f"critics/weight_{k}"] for k in range(5)])
        assert np.all(weights >= 0) and "critics/r2_aggregate_held_out" in rows[0][1]
        # NNLS may put all weight on one critic, so the fitted aggregate scores at least as well
        assert all(r["critics/r2_aggregate"] >= r["critics/r2_best"] - 1e-9 for r in scored)
    if options.get("mean_offset") == "fitted":  # a free constant: at least the anchored fit
        assert all("critics/offset" in r for r in scored)
        m, y, predictions = saved_window(tmp_path / "a")  # the GP's prior mean carries the offset
        assert m.offset != 0.0 and m.mean.offset == m.offset
        assert m.mean(m.theta[None])[0] == pytest.approx(m.center_data.objective + m.offset,
                                                          abs=1e-12)
        # (w, b) is the joint least-squares fit to the window's scores, redone here from them
        from bps.critics.validation import fitted_aggregate

        w, b = fitted_aggregate(y, predictions, m.center_data.objective, m.aggregation, True)
        np.testing.assert_array_equal(m.weights, w)
        assert m.offset == b
        assert all(r["critics/r2_aggregate"] >= max(r["critics/r2_best"], 0.0) - 1e-9
                   for r in scored)
    if "critic_score" in options:  # the rules judge by the score, critics/r2_k stays anchored
        m, y, predictions = saved_window(tmp_path / "a")
        np.testing.assert_array_equal(m.r2, r_squared(y, predictions))
        np.testing.assert_array_equal(m.scores, critic_scores(y, predictions, options["critic_score"]))
        assert not np.allclose(m.scores, m.r2)
        for r in scored:
            scores = np.array([r[f"critics/score_{k}"] for k in range(5)])
            if options["aggregation"] == "softmax":
                weights = np.array([r[f"critics/weight_{k}"] for k in range(5)])
                np.testing.assert_allclose(weights, np.exp(scores - scores.max())
                                           / np.exp(scores - scores.max()).sum(), rtol=1e-6)
    if options.get("aggregation") == "flat":  # m_θ = Ĵ(θ): the step is the flat-prior step
        stepped = [r for r in rows[0] if "step/cosine_with_flat_prior" in r]
        assert stepped and all(r[f"critics/weight_{k}"] == 0 for r in rows[0] for k in range(5)
                               if "critics/weight_0" in r)
        for r in stepped:
            assert r["step/prior_gradient_norm"] == 0
            assert r["step/cosine_with_flat_prior"] == pytest.approx(1.0, abs=1e-9)


def test_the_weight_gate_gives_a_flat_mean_when_held_out_r2_fails_and_changes_nothing_when_it_passes(
        tmp_path):
    from bps.run import Runner
    from bps.run.records import read_metrics
    from tests.run.tiny import strip_times

    def rows(name, **options):
        config = tiny_config("abs", tmp_path / name, episodes=30, weight_gate="off")
        Runner(config.replace(abs=dataclasses.replace(config.abs, **options))).run()
        return strip_times(read_metrics(tmp_path / name))

    plain = rows("plain")
    never = rows("never", aggregation="stacked", weight_gate="held-out", gate_r2=-1e300)
    assert all(r.pop("critics/gated", 0.0) == 0.0 for r in never)
    assert never == plain  # a gate that always passes is the stacked run, number for number
    always = rows("always", aggregation="stacked", weight_gate="held-out", gate_r2=1.0)
    judged = [r for r in always if "critics/gated" in r]
    assert judged and all(r["critics/gated"] == 1.0 for r in judged)  # R² ≤ 1 always
    for r in judged:
        assert all(r[f"critics/weight_{k}"] == 0 for k in range(5))
        if "step/prior_gradient_norm" in r:  # m_θ = Ĵ(θ): the flat-prior step
            assert r["step/prior_gradient_norm"] == 0
            assert r["step/cosine_with_flat_prior"] == pytest.approx(1.0, abs=1e-9)
    # the critics' own aggregate is still scored as if ungated (the same critics as `plain`
    # until the gate first changes a step)
    assert always[0]["critics/r2_aggregate"] == plain[0]["critics/r2_aggregate"]
    # with a fitted offset, a gated mean is the window's mean score: flat, through ȳ
    rows("offset", aggregation="stacked", weight_gate="held-out", gate_r2=1.0, mean_offset="fitted")
    from bps.run.checkpoint import load_checkpoint

    m = load_checkpoint(tmp_path / "offset").method
    y = np.array([p.objective for p in m.window])
    assert not m.weights.any()
    assert m.offset == pytest.approx(np.mean(y - m.center_data.objective), abs=1e-12)
    assert m.mean(m.window.last.theta[None])[0] == pytest.approx(np.mean(y), abs=1e-12)


def test_gated_offset_none_gives_a_closed_gate_the_centers_flat_mean_and_an_open_one_nothing_new(
        tmp_path):
    """--abs.gated-offset none: while the gate is closed m_θ = Ĵ(θ) everywhere (no offset), the
    critics and their fitted aggregate are scored as with the offset; a gate that never closes
    gives the fitted-offset run number for number."""
    from bps.run import Runner
    from bps.run.checkpoint import load_checkpoint
    from bps.run.records import read_metrics
    from tests.run.tiny import strip_times

    def run(name, **options):
        config = tiny_config("abs", tmp_path / name, episodes=30, weight_gate="off")
        options = {"weight_gate": "held-out", "mean_offset": "fitted", **options}
        Runner(config.replace(abs=dataclasses.replace(config.abs, **options))).run()
        return strip_times(read_metrics(tmp_path / name))

    fitted, centered = run("fitted", gate_r2=1.0), run("centered", gate_r2=1.0, gated_offset="none")
    m = load_checkpoint(tmp_path / "centered").method
    assert not m.weights.any() and m.offset == 0.0
    np.testing.assert_array_equal(m.mean(m.window.X[-3:]), np.full(3, m.center_data.objective))
    judged = [r for r in centered if "critics/gated" in r]
    assert judged and all(r["critics/gated"] == 1.0 and r["critics/offset"] == 0.0 for r in judged)
    assert any(r.get("critics/offset", 0.0) != 0.0 for r in fitted)
    # the same critics until the mean first changes a step: the same R² and held-out R²
    first = next(i for i, r in enumerate(fitted) if "critics/r2_aggregate" in r)
    for key in ("critics/r2_aggregate", "critics/r2_aggregate_held_out", "critics/r2_median"):
        assert centered[first][key] == fitted[first][key]
    assert run("open", gate_r2=-1e300, gated_offset="none") == run("open-fitted", gate_r2=-1e300)


def test_the_weight_gate_closes_at_its_threshold_and_not_below_and_without_a_held_out_r2(
        tmp_path, monkeypatch):
    """gated ⇔ not (held-out R² > gate_r2): at the window's own held-out value the weights go to
    0, one float below it they are the stacked fit, and a NaN (no point can be held out) gates."""
    from bps.critics.validation import fitted_aggregate
    from bps.run import Runner

    config = tiny_config("abs", tmp_path / "r", episodes=30)
    Runner(config.replace(abs=dataclasses.replace(config.abs, aggregation="stacked"))).run()
    m, y, predictions = saved_window(tmp_path / "r")

    def validate(threshold):
        m.config = m.config.replace(abs=dataclasses.replace(
            m.config.abs, weight_gate="held-out", gate_r2=threshold))
        m._validate()
        return m.metrics["critics/gated"], m.metrics["critics/r2_aggregate_held_out"]

    _, held_out = validate(-np.inf)
    assert np.isfinite(held_out)
    assert validate(held_out)[0] == 1.0 and not m.weights.any()
    assert validate(np.nextafter(held_out, -np.inf))[0] == 0.0
    w, _ = fitted_aggregate(y, predictions, m.center_data.objective, "stacked",
                            m.config.abs.mean_offset == "fitted")
    np.testing.assert_array_equal(m.weights, w)
    # no held-out R² (a window too small to hold a point out): no evidence, so gated
    monkeypatch.setattr("bps.methods.abs.held_out_r_squared", lambda *args: float("nan"))
    assert validate(-np.inf)[0] == 1.0 and not m.weights.any()


def test_options_that_need_torch_sampling_are_refused_on_the_numpy_path():
    from bps.errors import ConfigError

    with pytest.raises(ConfigError, match="minibatch-indices torch"):
        build_with(center_return_fraction=0.5)


def test_a_checkpoint_with_centre_returns_loads(tmp_path):
    from bps.run import Runner
    from bps.run.checkpoint import load_checkpoint

    config = tiny_config("abs", tmp_path / "r", episodes=30)
    options = {"minibatch_indices": "torch", "center_return_fraction": 0.25}
    Runner(config.replace(abs=dataclasses.replace(config.abs, **options))).run()
    method = load_checkpoint(tmp_path / "r").method
    assert method.center_data.returns is not None and method.mean.advantages.policy.squash == "tanh"


def _advance(m, tells):
    """Play `tells` requests of method `m` with real episodes (serially, in this process)."""
    from bps.envs.evaluator import EvalJob, Evaluator

    with Evaluator(m.config.env, 1) as evaluator:
        for t in range(tells):
            request = m.ask()
            m.tell(evaluator([EvalJob(p, tuple(range(t * 10, t * 10 + request.episodes)))
                              for p in request.policies]))


def test_within_an_iteration_whose_queries_do_not_train_the_critics_each_policy_is_scored_once(
        monkeypatch):
    """query_training = last-query: the remembered predictions equal fresh ones, and after a query
    only the new policy goes through the critics for m_θ(X) (and θ once, for the acquisition's
    ∇m_θ(θ), which needs autograd); the R² scores only the new datum."""
    import bps.critics.advantage_mean as am
    import bps.methods.abs as abs_module
    from bps.critics.advantage_mean import AdvantageMean
    from bps.critics.validation import predict_returns, r_squared

    m = build_with(query_training="last-query", validation_states=16)  # as abs-fast
    assert m.config.abs.td_steps_query > 0
    _advance(m, 3)  # center, design, new center: the critics were trained, then one query
    scored = []
    original = am.advantages
    monkeypatch.setattr(am, "advantages", lambda e, p, thetas, *rest: (
        scored.append(len(thetas)), original(e, p, thetas, *rest))[1])
    validated, predict = [], abs_module.predict_advantages
    monkeypatch.setattr(abs_module, "predict_advantages", lambda e, thetas, *rest: (
        validated.append(len(thetas)), predict(e, thetas, *rest))[1])
    version = m.ensemble.version
    _advance(m, 1)  # a query: its prediction (not remembered), its datum, the GP fit on the
    # window, the next acquisition
    assert m.ensemble.version == version and scored == [1, 1, 1] and validated == [1]
    window = m.config.bo.window
    points = list(m.window)
    assert len(points) == window
    X, y = np.stack([p.theta for p in points]), np.array([p.objective for p in points])
    fresh = predict_returns(m.ensemble, X, [p.validation_sample for p in points], m.theta,
                            m.center_data.objective, m.policy_form())
    np.testing.assert_allclose(m.r2, r_squared(y, fresh), rtol=1e-5, atol=1e-6)
    anew = AdvantageMean(m.ensemble, m.weights, m.theta, m.center_data.objective,
                         m.center_data.sample, m.policy_form(), offset=m.offset)
    np.testing.assert_allclose(m.mean(X), anew(X), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(m.mean.gradient(m.theta), anew.gradient(m.theta), rtol=1e-5)


def test_critics_trained_after_a_query_are_scored_afresh():
    m = build("abs-paper")
    assert m.config.abs.query_training == "each-query"
    _advance(m, 3)
    before = m.ensemble.version
    _advance(m, 1)
    assert m.ensemble.version == before + 1 and m.computed_for == (before + 1, m.iteration)


def test_the_queries_training_steps_are_spent_after_the_last_query_before_the_step():
    m = build_with(query_training="last-query")
    a, queries = m.config.abs, m.config.bo.queries
    _advance(m, 3)  # iteration 0 (center, design), then iteration 1's center
    steps = m.ensemble.steps
    _advance(m, queries - 1)  # all but the last query: nothing trained
    assert m.ensemble.steps == steps and m.deferred_steps == (queries - 1) * a.td_steps_query
    step_sees = []
    original = type(m).step
    m.step = lambda gp, theta: (step_sees.append(m.ensemble.steps), original(m, gp, theta))[1]
    _advance(m, 1)  # the last query: all its iteration's query steps, then the step
    assert m.ensemble.steps == steps + queries * a.td_steps_query == step_sees[0]
    assert m.deferred_steps == 0 and m.iteration == 2


def test_window_normalizer_measured_scores_each_datum_under_the_normalizer_it_was_played_under(
        tmp_path):
    """Each datum keeps the normalizer of its iteration; without normalization `measured` gives
    the same numbers as `current`, and with it the scores differ once the normalizer moved."""
    from bps.run import Runner
    from bps.run.checkpoint import load_checkpoint
    from bps.run.records import read_metrics
    from tests.run.tiny import strip_times

    rows = {}
    for normalize in (False, True):
        for rule in ("current", "measured"):
            config = tiny_config("abs", tmp_path / f"{normalize}-{rule}", episodes=30)
            config = config.replace(
                env=dataclasses.replace(config.env, normalize_observations=normalize),
                abs=dataclasses.replace(config.abs, window_normalizer=rule))
            Runner(config).run()
            rows[normalize, rule] = strip_times(read_metrics(config.run.out))
    assert rows[False, "current"] == rows[False, "measured"]
    r2 = [[r.get("critics/r2_aggregate") for r in rows[True, rule]]
          for rule in ("current", "measured")]
    assert r2[0] != r2[1]
    m = load_checkpoint(tmp_path / "True-measured").method
    measured = [p.normalizer for p in m.window]
    assert measured[0].n < m.normalizer.n  # played before the last update
    assert len({n.n for n in measured}) > 1  # the window spans updates


@pytest.mark.parametrize("arm", ["abs-single", "abs-average", "abs-softmax", "abs-average-reset"])
def test_fig4_arms_ablate_the_papers_abs_in_weights_and_reset_only(arm):
    from bps.configure import make_config

    full = get_method(arm).ablation_of
    assert full == "abs-paper"
    base, variant = make_config(full, "swimmer"), make_config(arm, "swimmer")
    changed = {f.name for f in dataclasses.fields(base.abs)
               if getattr(base.abs, f.name) != getattr(variant.abs, f.name)}
    assert changed and changed <= {"critics", "aggregation", "reset_worst"}
    assert variant.replace(abs=base.abs) == base.replace(method=arm)


class LinearMean:
    """m(x) = a + gᵀx, a prior mean with a known gradient."""

    learns_constant = False

    def __init__(self, a, g):
        self.a, self.g = a, np.asarray(g, dtype=float)

    def __call__(self, X):
        return self.a + X @ self.g

    def gradient(self, x):
        return self.g.copy()


@pytest.mark.parametrize("g", [[0.0, 0.0], [2.0, 1.0], [-3.0, 1.0]])
def test_critic_turn_compares_the_step_with_the_flat_prior_step_of_the_same_gp(g):
    """Against the oracle's dense re-derivation: the prior's and the data's parts of μ′, and
    the cosine between v* and the direction with the mean frozen at m(θ)."""
    from bps.methods.critic_turn import critic_turn
    from tests.methods import oracle

    mean, theta = LinearMean(0.3, g), np.array([0.005, -0.004])
    gp = GradientGP(oracle.X, oracle.Y, mean, oracle.HYPERS)
    posterior = gp.gradient_posterior(theta)
    direction = gp.ascent(theta, posterior).direction
    np.testing.assert_array_equal(direction, gp.ascent(theta).direction)
    data, Sigma = oracle.gradient_posterior(theta, y=oracle.Y - mean(oracle.X))
    np.testing.assert_allclose(direction, np.linalg.solve(Sigma, data + mean.g), rtol=1e-6)
    flat_hypers = oracle.HYPERS._replace(constant=oracle.HYPERS.constant + mean(theta[None])[0])
    flat_mu, _ = oracle.gradient_posterior(theta, h=flat_hypers)
    flat = np.linalg.solve(Sigma, flat_mu)  # Σ′ does not depend on the mean
    metrics = critic_turn(gp, theta, posterior, direction)
    cosine = direction @ flat / np.linalg.norm(direction) / np.linalg.norm(flat)
    assert metrics["step/cosine_with_flat_prior"] == pytest.approx(cosine, rel=1e-6)
    assert metrics["step/prior_gradient_norm"] == pytest.approx(np.linalg.norm(g))
    assert metrics["step/data_gradient_norm"] == pytest.approx(np.linalg.norm(data), rel=1e-6)
    if not any(g):  # a flat prior mean: nothing turned
        assert metrics["step/cosine_with_flat_prior"] == pytest.approx(1.0)


def test_recent_rows_window_are_the_windows_own_episodes(tmp_path):
    from bps.run import Runner
    from bps.run.checkpoint import load_checkpoint
    config = tiny_config("abs", tmp_path, episodes=40)
    Runner(config.replace(abs=dataclasses.replace(
        config.abs, minibatch_indices="torch", recent_fraction=1.0, recent_rows="window"))).run()
    m = load_checkpoint(tmp_path).method
    assert len(m.window) == m.config.bo.window
    # the newest rows: those of the window's own episodes
    assert m.recent_transitions() == sum(p.transitions for p in m.window) < m.buffer.size


def test_recent_rows_window_without_a_recent_share_is_refused():
    from bps.configure import make_config
    from bps.errors import ConfigError

    config = make_config("abs", "swimmer")
    bad = config.replace(abs=dataclasses.replace(config.abs, recent_rows="window"))
    with pytest.raises(ConfigError, match="recent_rows=window.*--abs.recent-fraction"):
        bad.validate(get_method("abs").requires)


@pytest.mark.parametrize("query_training", ["each-query", "last-query"])
def test_each_datum_buys_the_fixed_td_steps_of_its_role(query_training):
    """The first center trains td_steps_first TD steps, every later center td_steps_center and
    every query td_steps_query, however long its episodes (with last-query, all the queries'
    steps after the last one)."""
    from bps.envs.evaluator import EvalJob, Evaluator

    m = build_with(td_steps_first=30, td_steps_center=20, td_steps_query=5,
                   query_training=query_training)
    a = m.config.abs
    expected, bought, deferred = [], [], 0
    with Evaluator(m.config.env, 1) as evaluator:
        for t in range(3 + 2 * m.config.bo.queries):  # iteration 0, then two more
            request = m.ask()
            steps = m.ensemble.steps
            results = evaluator([EvalJob(p, tuple(range(t * 10, t * 10 + request.episodes)))
                                 for p in request.policies])
            first = t == 0
            m.tell(results)
            wanted = (a.td_steps_first if first else
                      a.td_steps_query if request.role == "query" else a.td_steps_center)
            if query_training == "last-query" and request.role == "query":
                deferred += wanted
                wanted, deferred = (deferred, 0) if request.ends_iteration else (0, deferred)
            expected.append(wanted)
            bought.append(m.ensemble.steps - steps)
    assert bought == expected and {30, 20} <= set(bought)
    assert (5 in bought) == (query_training == "each-query")  # else 2 queries' 10 at once


def test_a_flat_acquisition_mean_scores_queries_as_the_same_gp_with_its_mean_frozen_at_theta():
    """acquisition_mean=flat: α(z) is MPD's on the GP whose prior mean is the constant m(θ), so it
    differs from the advantage mean's wherever ∇m ≠ 0, and the posterior at θ is the same."""
    from bps.acquisition.gradient_information import MPDAcquisition

    class Tilted:  # m(x) = 0.3 + w·x, ∇m = w
        learns_constant = False

        def __init__(self, w):
            self.w = w

        def __call__(self, X):
            return 0.3 + np.atleast_2d(X) @ self.w

        def gradient(self, x):
            return self.w

    rng = np.random.default_rng(1)
    m = build_with(acquisition_mean="flat")
    d = m.theta.shape[0]
    X = 0.01 * rng.standard_normal((8, d))
    theta = X[0]
    gp = GradientGP(X, rng.standard_normal(8), Tilted(rng.standard_normal(d)),
                    Hyperparameters(np.full(d, 0.02), 1.0, 1e-2, 0.1))
    Z = theta + 0.01 * rng.standard_normal((5, d))
    flat = m.acquisition(gp, theta)
    advantage = build_with().acquisition(gp, theta)
    frozen = GradientGP(X, gp.y, ZeroMean(), gp.hypers._replace(constant=0.1 + 0.3 + theta @ gp.mean.w))
    np.testing.assert_allclose(flat(Z), MPDAcquisition(frozen, theta)(Z), rtol=1e-10)
    assert not np.allclose(flat(Z), advantage(Z))
    np.testing.assert_allclose(flat.posterior.covariance, advantage.posterior.covariance)


@pytest.mark.parametrize("options", [{"mean_offset": "none", "weight_gate": "held-out"},
                                     {"mean_offset": "fitted", "weight_gate": "off"}])
def test_gated_offset_none_without_an_offset_or_a_gate_changes_nothing(tmp_path, options):
    """Without the offset there is none to drop, and without the gate no gate closes: the run
    with --abs.gated-offset none is the fitted one number for number."""
    from bps.run import Runner
    from bps.run.records import read_metrics
    from tests.run.tiny import strip_times

    def run(name, **more):
        config = tiny_config("abs", tmp_path / name, episodes=30, weight_gate="off")
        Runner(config.replace(abs=dataclasses.replace(config.abs, **options, **more))).run()
        return strip_times(read_metrics(tmp_path / name))

    assert run("none", gate_r2=1.0, gated_offset="none") == run("fitted", gate_r2=1.0)
