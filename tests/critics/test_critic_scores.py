"""critic_score: each critic's R² as the reset rule and the R²-weighted rules judge it, against
fits written out by brute force (a scalar minimizer for the constant, least squares for the
constant and the scale)."""

import numpy as np
import pytest
import scipy.optimize

from bps.critics.validation import critic_scores, critic_weights, r_squared


def window(seed=0, K=6, n=21):
    rng = np.random.default_rng(seed)
    y = rng.standard_normal(n)
    predictions = rng.uniform(-3, 3, (K, 1)) * y + rng.standard_normal((K, n)) + rng.uniform(-2, 2, (K, 1))
    return y, predictions


def sst(y):
    return float(((y - y.mean()) ** 2).sum())


@pytest.mark.parametrize("seed", range(4))
def test_offset_score_is_the_r2_with_each_critics_best_constant(seed):
    y, predictions = window(seed)
    expected = []
    for p in predictions:
        best = scipy.optimize.minimize_scalar(lambda b, p=p: ((y - p - b) ** 2).sum())
        expected.append(1 - best.fun / sst(y))
    np.testing.assert_allclose(critic_scores(y, predictions, "offset"), expected, rtol=1e-7)


@pytest.mark.parametrize("seed", range(4))
def test_affine_score_is_the_r2_of_each_critics_best_scale_and_constant_signed_by_the_scale(seed):
    y, predictions = window(seed)
    scores = critic_scores(y, predictions, "affine")
    for p, score in zip(predictions, scores, strict=True):
        design = np.stack([p, np.ones_like(p)], 1)
        (c, _), residual, *_ = np.linalg.lstsq(design, y, rcond=None)
        assert abs(score) == pytest.approx(1 - residual[0] / sst(y), rel=1e-9)
        assert np.sign(score) == np.sign(c)
    assert (scores < 0).any() and (scores > 0).any()  # the window holds both kinds


def test_anchored_is_the_papers_r2():
    y, predictions = window()
    np.testing.assert_array_equal(critic_scores(y, predictions, "anchored"), r_squared(y, predictions))


def test_a_critic_right_up_to_a_constant_or_a_scale_is_judged_right_by_the_rules_that_allow_it():
    y = np.random.default_rng(1).standard_normal(21)
    predictions = np.stack([y + 3.0, 5 * y + 3.0, -y, np.zeros(21) + 0.1])
    anchored = critic_scores(y, predictions, "anchored")
    offset = critic_scores(y, predictions, "offset")
    affine = critic_scores(y, predictions, "affine")
    assert anchored[0] < 0 and offset[0] == pytest.approx(1) and affine[0] == pytest.approx(1)
    assert offset[1] < 0 and affine[1] == pytest.approx(1)  # 5× too large: only affine forgives
    assert affine[2] == pytest.approx(-1)  # backwards: the reset rule's "< 0" still sees it
    assert offset[3] == pytest.approx(0) and affine[3] == pytest.approx(0, abs=1e-12)  # a constant


def test_r2_weighted_rules_weigh_by_the_chosen_score():
    y, predictions = window(2, K=5)
    for score in ("anchored", "offset", "affine"):
        s = critic_scores(y, predictions, score)
        np.testing.assert_allclose(critic_weights(y, predictions, 0.0, "softmax", score),
                                   np.exp(s - s.max()) / np.exp(s - s.max()).sum())
        assert critic_weights(y, predictions, 0.0, "max", score)[np.argmax(s)] == 1


def test_a_window_of_equal_scores_gives_r2_one_for_exact_and_zero_for_any_other_prediction():
    y = np.full(21, 0.1 * 3)  # every policy balanced to the horizon, say
    predictions = np.stack([y, y + 1e-3, y - 5.0, np.linspace(0, 1, 21)])
    np.testing.assert_array_equal(r_squared(y, predictions), [1, 0, 0, 0])
    np.testing.assert_array_equal(r_squared(np.zeros(5), np.zeros((1, 5))), [1])
    for score in ("anchored", "offset", "affine"):
        assert np.all(np.isfinite(critic_scores(y, predictions, score)))
        assert np.all(critic_scores(y, predictions, score) >= 0)  # the reset rule spares them all
    y[3] += 1e-6  # not equal: the usual R²
    assert r_squared(y, y[None] + 1e-6)[0] == pytest.approx(1 - 21e-12 / ((y - y.mean()) ** 2).sum())
