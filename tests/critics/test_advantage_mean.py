"""The advantage mean: m_θ(θ) = Ĵ(θ), ∇m_θ(θ) is the deterministic policy gradient of the
critics (computed independently here), and its gradient matches finite differences."""

import numpy as np
import pytest
import torch

from bps.critics.advantage_mean import AdvantageMean
from bps.critics.ensemble import CriticEnsemble
from bps.critics.state_sample import StateSample
from bps.critics.validation import aggregation_weights, predict_returns, r_squared
from bps.envs.rollout import Episode, Transitions
from bps.policies import Normalizer
from bps.policies.torch_form import PolicyForm

OBS, ACT = 3, 2


def form(norm):
    return PolicyForm(ACT, OBS, norm, "tanh", torch.float64)


def setup(seed=0):
    rng = np.random.default_rng(seed)
    ens = CriticEnsemble(3, OBS, ACT, 16, 0.01, 1e-3, seed=seed, dtype=torch.float64)
    states = rng.standard_normal((40, OBS))
    sample = StateSample(states, 0.99 ** np.arange(40) / 2)
    norm = Normalizer.identity(OBS).update(rng.standard_normal((100, OBS)) * 2 + 1)
    theta = 0.3 * rng.standard_normal(OBS * ACT)
    weights = np.array([0.2, 0.5, 0.3])
    return (ens, AdvantageMean(ens, weights, theta, 0.7, sample, form(norm)), theta, sample,
            norm, weights)


def test_mean_at_the_center_is_the_measured_return():
    _, mean, theta, *_ = setup()
    assert mean(theta[None])[0] == pytest.approx(0.7, abs=1e-12)


def test_gradient_at_the_center_is_the_deterministic_policy_gradient():
    ens, mean, theta, sample, norm, weights = setup()
    # DPG written out: Σ_k w_k Σ_j ω_j ∇_a Q̄_k(s_j, a)|_{a=π_θ(s_j)} ∂π_θ(s_j)/∂θ
    s = torch.tensor(norm(sample.states))
    W = torch.tensor(theta).reshape(ACT, OBS)
    a = torch.tanh(s @ W.T).requires_grad_(True)
    q = ens.q_mean(s, a)  # K x b
    (dq_da,) = torch.autograd.grad((torch.tensor(weights)[:, None] * q).sum(0)
                                   @ torch.tensor(sample.weights), a)
    # ∂a_i/∂W_ij = (1 − a_i²) ŝ_j
    dpg = torch.einsum("ba,bo->ao", dq_da * (1 - a.detach() ** 2), s).reshape(-1).numpy()
    np.testing.assert_allclose(mean.gradient(theta), dpg, rtol=1e-9, atol=1e-12)


def test_gradient_matches_finite_differences_away_from_the_center():
    _, mean, theta, *_ = setup(1)
    x = theta + 0.05 * np.random.default_rng(3).standard_normal(theta.shape)
    h = 1e-6
    fd = np.array([(mean((x + h * e)[None])[0] - mean((x - h * e)[None])[0]) / (2 * h)
                   for e in np.eye(len(x))])
    np.testing.assert_allclose(mean.gradient(x), fd, rtol=1e-5, atol=1e-8)


def test_batched_values_equal_one_by_one():
    _, mean, theta, *_ = setup(2)
    X = theta + 0.1 * np.random.default_rng(4).standard_normal((37, len(theta)))
    np.testing.assert_allclose(mean(X), np.concatenate([mean(x[None]) for x in X]), rtol=1e-12)


def test_validation_uses_each_policys_own_states():
    ens, mean, theta, sample, norm, _ = setup(3)
    X = np.stack([theta, theta + 0.1])
    own = [sample, StateSample(sample.states[:10] + 1.0, sample.weights[:10])]
    pred = predict_returns(ens, X, own, theta, 0.7, form(norm))
    assert pred.shape == (3, 2)
    np.testing.assert_allclose(pred[:, 0], 0.7, atol=1e-12)  # the center predicts Ĵ(θ) exactly
    alone = AdvantageMean(ens, np.eye(3)[1], theta, 0.7, own[1], form(norm))
    assert pred[1, 1] == pytest.approx(alone(X[1:])[0], rel=1e-10)


def test_r_squared_and_weights():
    y = np.array([1.0, 2.0, 3.0])
    np.testing.assert_allclose(r_squared(y, np.stack([y, y.mean() + 0 * y, 2 * y])),
                               [1.0, 0.0, 1 - 14 / 2])
    w = aggregation_weights(np.array([0.5, -1.0, 0.2]), "softmax")
    np.testing.assert_allclose(w, np.exp([0.5, -1.0, 0.2]) / np.exp([0.5, -1.0, 0.2]).sum())
    np.testing.assert_array_equal(aggregation_weights(np.array([0.1, 0.9]), "max"), [0.0, 1.0])
    np.testing.assert_array_equal(aggregation_weights(np.array([0.1, 0.9]), "single"), [1.0, 0.0])


def test_state_sample_is_exact_or_unbiased():
    rng = np.random.default_rng(0)
    eps = [Episode(0.0, 0.0, T, 0.99 ** np.arange(T),
                   Transitions(rng.standard_normal((T, 2)), np.zeros((T, 1)), np.zeros(T),
                               np.zeros((T, 2)), np.zeros(T, bool))) for T in (50, 80)]
    exact = StateSample.from_episodes(eps, 0, rng)
    f = exact.states[:, 0] ** 2
    total = (exact.weights * f).sum()
    assert exact.weights.sum() == pytest.approx((eps[0].weights.sum() + eps[1].weights.sum()) / 2)
    estimates = []
    for _ in range(300):
        s = StateSample.from_episodes(eps, 20, rng)
        estimates.append((s.weights * s.states[:, 0] ** 2).sum())
    assert np.mean(estimates) == pytest.approx(total, rel=4 * np.std(estimates) / np.sqrt(300) / total)


def test_stacked_weights_are_the_non_negative_least_squares_fit_of_the_advantages():
    from bps.critics.validation import aggregated, critic_weights, held_out_r_squared

    rng = np.random.default_rng(3)
    J, n = 0.4, 30
    adv = rng.standard_normal((3, n))
    y = J + 0.5 * adv[0] + 0.2 * adv[2] + 0.01 * rng.standard_normal(n)
    predictions = J + adv
    predictions[1] = J - 3 * adv[0]  # anti-correlated: must get weight 0, not a negative one
    w = critic_weights(y, predictions, J, "stacked")
    assert w[1] == 0.0 and np.all(w >= 0)
    np.testing.assert_allclose(w, [0.5, 0.0, 0.2], atol=0.01)
    # brute force: no non-negative w on a grid fits better
    residual = ((aggregated(w, predictions, J, "stacked") - y) ** 2).sum()
    grid = np.linspace(0, 1, 21)
    best = min(((J + np.einsum("k,kn->n", np.array([a, b, c]), predictions - J) - y) ** 2).sum()
               for a in grid for b in grid for c in grid)
    assert residual <= best + 1e-12
    # critics that predict only noise get w ≈ 0: the flat mean m = Ĵ(θ)
    noise = J + 5 * rng.standard_normal((2, n))
    flat = critic_weights(y, noise, J, "stacked")
    assert flat.sum() < 0.05
    # held out, a good fit keeps its R²; the softmax rule's held-out R² equals its in-sample one
    # up to the held-out point's effect on the weights
    assert held_out_r_squared(y, predictions, J, "stacked") > 0.9
    soft = held_out_r_squared(y, predictions, J, "softmax")
    w_soft = critic_weights(y, predictions, J, "softmax")
    in_sample = r_squared(y, aggregated(w_soft, predictions, J, "softmax")[None])[0]
    assert abs(soft - in_sample) < 0.1


def test_a_fitted_offset_is_the_least_squares_constant_jointly_with_the_stacked_weights():
    """mean_offset=fitted: y ≈ Ĵ(θ) + b + Σ w_k (ŷ_k − Ĵ(θ)) with w ≥ 0 and b free. Recovers a
    planted (w, b); no (w, b) on a grid fits better; for weights that sum to 1, b is the mean
    residual; held out, a fitted constant beats the anchored mean when the anchor is off."""
    from bps.critics.validation import aggregated, fitted_aggregate, held_out_r_squared

    rng = np.random.default_rng(5)
    J, n = 0.4, 40
    adv = rng.standard_normal((2, n))
    y = J - 0.3 + 0.6 * adv[0] + 0.01 * rng.standard_normal(n)  # the anchor Ĵ(θ) is 0.3 too high
    predictions = J + adv
    w, b = fitted_aggregate(y, predictions, J, "stacked", True)
    np.testing.assert_allclose(w, [0.6, 0.0], atol=0.01)
    assert b == pytest.approx(-0.3, abs=0.01)
    residual = ((aggregated(w, predictions, J, "stacked", b) - y) ** 2).sum()
    best = np.inf
    for w0 in np.linspace(0, 1, 41):
        for w1 in np.linspace(0, 1, 41):
            r = y - J - w0 * adv[0] - w1 * adv[1]
            best = min(best, ((r - r.mean()) ** 2).sum())  # the best b for these weights
    assert residual <= best + 1e-12
    assert not fitted_aggregate(y, predictions, J, "stacked", False)[1]  # no offset: b = 0
    # a rule whose weights are not fitted to y: the weights stay, b is the mean residual
    w_soft, b_soft = fitted_aggregate(y, predictions, J, "softmax", True)
    np.testing.assert_array_equal(w_soft, fitted_aggregate(y, predictions, J, "softmax", False)[0])
    assert b_soft == pytest.approx(np.mean(y - w_soft @ predictions), abs=1e-12)
    flat_w, flat_b = fitted_aggregate(y, predictions, J, "flat", True)
    assert not flat_w.any() and flat_b == pytest.approx(np.mean(y) - J, abs=1e-12)
    assert held_out_r_squared(y, predictions, J, "stacked", True) > 0.95
    assert held_out_r_squared(y, predictions, J, "stacked", False) < 0.9


def _fit_written_out(y, P, J, rule, fit_offset):
    """(w, b) on (y, P) by other means than validation.py: SciPy's bounded least squares for
    stacked (w ≥ 0, b free), the softmax of the critics' R² by hand, and b the mean residual."""
    import scipy.optimize

    A = (P - J).T
    if rule == "stacked":
        if not fit_offset:
            return scipy.optimize.nnls(A, y - J)[0], 0.0
        K = P.shape[0]
        fit = scipy.optimize.lsq_linear(np.column_stack([A, np.ones(len(y))]), y - J,
                                        bounds=([0.0] * K + [-np.inf], [np.inf] * (K + 1)),
                                        method="bvls", tol=1e-14)
        return fit.x[:K], fit.x[K]
    if rule == "softmax":
        r2 = 1 - ((P - y) ** 2).sum(1) / ((y - y.mean()) ** 2).sum()
        w = np.exp(r2 - r2.max()) / np.exp(r2 - r2.max()).sum()
    else:  # flat
        w = np.zeros(P.shape[0])
    return w, (float(np.mean(y - J - A @ w)) if fit_offset else 0.0)


@pytest.mark.parametrize("rule", ["stacked", "softmax", "flat"])
@pytest.mark.parametrize("fit_offset", [False, True])
def test_held_out_r2_refits_the_weights_and_the_offset_without_the_held_out_point(rule, fit_offset):
    """Leave-one-out against a loop written out here: each point is predicted by (w, b) fitted
    on the others. On critics that predict only noise the in-sample stacked fit is flattered and
    the held-out one is not, so a version that scores in sample, or keeps the full window's b,
    fails."""
    from bps.critics.validation import aggregated, fitted_aggregate, held_out_r_squared

    rng = np.random.default_rng(0)
    J, n = 0.4, 8
    y = J + rng.standard_normal(n)
    P = J + rng.standard_normal((5, n))
    held = np.empty(n)
    for i in range(n):
        keep = np.arange(n) != i
        w, b = _fit_written_out(y[keep], P[:, keep], J, rule, fit_offset)
        held[i] = J + b + w @ (P[:, i] - J)
    expected = 1 - ((y - held) ** 2).sum() / ((y - y.mean()) ** 2).sum()
    assert held_out_r_squared(y, P, J, rule, fit_offset) == pytest.approx(expected, abs=1e-9)
    w, b = fitted_aggregate(y, P, J, rule, fit_offset)
    w_ref, b_ref = _fit_written_out(y, P, J, rule, fit_offset)
    np.testing.assert_allclose(w, w_ref, atol=1e-9)
    assert b == pytest.approx(b_ref, abs=1e-9)
    if rule == "stacked":  # noise fitted in sample is not there held out
        assert r_squared(y, aggregated(w, P, J, rule, b)[None])[0] > expected + 0.2


def test_aggregated_adds_the_offset_for_every_rule():
    from bps.critics.validation import aggregated

    rng = np.random.default_rng(2)
    J, b = 0.4, -0.15
    P = J + rng.standard_normal((3, 6))
    w = np.array([0.2, 0.5, 0.3])
    np.testing.assert_allclose(aggregated(w, P, J, "softmax", b), b + w @ P, atol=1e-12)
    np.testing.assert_allclose(aggregated(w, P, J, "mean", b), b + w @ P, atol=1e-12)
    np.testing.assert_allclose(aggregated(w, P, J, "stacked", b), J + b + w @ (P - J), atol=1e-12)
    np.testing.assert_allclose(aggregated(np.zeros(3), P, J, "flat", b), np.full(6, J + b), atol=1e-12)


def test_the_advantage_mean_with_an_offset_passes_through_j_hat_plus_b_with_the_same_gradient():
    from bps.critics.advantage_mean import AdvantageMean

    ens, _, theta, sample, norm, weights = setup(0)
    plain = AdvantageMean(ens, weights, theta, 0.7, sample, form(norm))
    shifted = AdvantageMean(ens, weights, theta, 0.7, sample, form(norm), offset=-0.25)
    X = theta + 0.1 * np.random.default_rng(1).standard_normal((4, theta.size))
    assert shifted(theta[None])[0] == pytest.approx(0.7 - 0.25, abs=1e-12)
    np.testing.assert_allclose(shifted(X), plain(X) - 0.25, atol=1e-12)
    np.testing.assert_array_equal(shifted.gradient(X[0]), plain.gradient(X[0]))


def test_window_policies_act_under_the_normalizer_they_were_played_under():
    """x under an older normalizer N_old (same mean, other scale) is the controller
    W·diag(σ/σ_old) under today's: predicting x with `normalizers=[N_old]` must equal predicting
    that rescaled θ with today's normalizer; and today's normalizer given explicitly changes
    nothing, bit for bit."""
    from bps.critics.validation import predict_advantages

    ens, _, theta, sample, norm, _ = setup(2)
    old = norm._replace(m2=norm.m2 * np.array([0.25, 4.0, 1.7]))  # σ_old = σ·(0.5, 2, √1.7)
    x = theta + 0.2 * np.random.default_rng(4).standard_normal(theta.shape)
    W = x.reshape(ACT, OBS)
    rescaled = (W * (norm.std / old.std)).reshape(-1)
    policy = form(norm)
    as_played = predict_advantages(ens, x[None], [sample], theta, policy, [old])
    equivalent = predict_advantages(ens, rescaled[None], [sample], theta, policy)
    torch.testing.assert_close(as_played, equivalent, rtol=1e-10, atol=1e-12)
    assert not torch.allclose(as_played, predict_advantages(ens, x[None], [sample], theta, policy))
    assert torch.equal(predict_advantages(ens, x[None], [sample], theta, policy, [norm]),
                       predict_advantages(ens, x[None], [sample], theta, policy))


def test_a_checkpointed_advantage_mean_keeps_its_computed_advantages_and_gives_the_same_values():
    """The advantages computed so far come back as they were (not recomputed), and new policies
    are computed as the original computes them."""
    from bps.critics.advantage_mean import CenterAdvantages
    from tests.state_copy import through_checkpoint

    ens, mean, theta, *_ = setup()
    rng = np.random.default_rng(4)
    X = theta + 0.1 * rng.standard_normal((20, OBS * ACT))
    mean(X)  # 20 advantages in the cache, in two chunks
    table = CenterAdvantages.from_state_dict(through_checkpoint(mean.advantages.state_dict()),
                                             ens, OBS * ACT)
    copy = AdvantageMean.from_state_dict(through_checkpoint(mean.state_dict()), table)
    assert list(copy.advantages.known) == list(mean.advantages.known)
    for k, v in mean.advantages.known.items():
        assert torch.equal(copy.advantages.known[k], v)
    new = theta + 0.1 * rng.standard_normal((5, OBS * ACT))
    both = np.concatenate([X[:3], new])
    np.testing.assert_array_equal(copy(both), mean(both))
    np.testing.assert_array_equal(copy.gradient(new[0]), mean.gradient(new[0]))
    assert copy.advantages.ensemble is ens
