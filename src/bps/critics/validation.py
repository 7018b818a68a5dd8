"""How well each critic predicts measured returns (R²), and the aggregation weights (§6)."""

from __future__ import annotations

import numpy as np
import scipy.optimize
import torch

from bps.config import Aggregation, CriticScore
from bps.critics.ensemble import CriticEnsemble
from bps.critics.state_sample import StateSample
from bps.policies.normalizer import Normalizer
from bps.policies.torch_form import PolicyForm


def r_squared(y: np.ndarray, predictions: np.ndarray) -> np.ndarray:
    """R² = 1 − Σ(y − ŷ)²/Σ(y − ȳ)² of each row of `predictions` (`K x n`) against `y` (`n`).

    Where the scores are all equal (to 12 digits; e.g. every window policy of InvertedPendulum
    balances to the horizon) R² is undefined; as scikit-learn's `r2_score` does, it is then 1
    for predictions as equal to y and 0 for any other: nothing to explain, and no critic is
    judged worse than a constant (nor reset) for it."""
    residual = ((predictions - y) ** 2).sum(-1)
    tolerance = len(y) * (1e-12 * float(np.abs(y).max(initial=0.0))) ** 2
    total = float(((y - y.mean()) ** 2).sum())
    if total <= tolerance:
        return np.where(residual <= tolerance, 1.0, 0.0)
    return 1.0 - residual / total


def critic_scores(y: np.ndarray, predictions: np.ndarray, score: CriticScore) -> np.ndarray:
    """Each critic's R² on the window (`K`) as the reset rule and the R²-weighted rules judge it
    (`ABSConfig.critic_score`): of its predictions as they are (anchored, the paper), with its
    own best constant b_k added (offset: R² of ŷ_k + b_k, b_k its mean residual), or with its own
    best constant and scale (affine: R² of c_k ŷ_k + b_k minimized over both, the squared
    correlation, given the sign of c_k, negative when the critic orders the window backwards)."""
    if score == "anchored":
        return r_squared(y, predictions)
    if score == "offset":
        return r_squared(y, predictions + (y - predictions).mean(-1, keepdims=True))
    y_centered = y - y.mean()
    p_centered = predictions - predictions.mean(-1, keepdims=True)
    covariance = p_centered @ y_centered
    spread = (p_centered**2).sum(-1) * float(y_centered @ y_centered)
    return np.sign(covariance) * covariance**2 / np.maximum(spread, 1e-300)


def predict_returns(ensemble: CriticEnsemble, thetas: np.ndarray, samples: list[StateSample],
                    center: np.ndarray, center_return: float, policy: PolicyForm) -> np.ndarray:
    """Each critic's prediction of J(x_i) on x_i's **own** visited states (performance-
    difference lemma with Q ≈ Q^{π_θ}): Ĵ(θ) + Σ_j ω_ij [Q̄_k(s, π_{x_i}(s)) − Q̄_k(s, π_θ(s))].
    Returns `K x n`."""
    return center_return + predict_advantages(ensemble, thetas, samples, center,
                                              policy).double().numpy()


def predict_advantages(ensemble: CriticEnsemble, thetas: np.ndarray, samples: list[StateSample],
                       center: np.ndarray, policy: PolicyForm,
                       normalizers: list[Normalizer] | None = None) -> torch.Tensor:
    """The advantage part of `predict_returns`, `K x n` in the critics' dtype. With
    `normalizers` (one per policy), x_i acts on its states as normalized by its own (the one it
    was played under) instead of `policy`'s; the critics always see `policy`'s."""
    dtype = ensemble.dtype
    states = np.concatenate([s.states for s in samples])
    obs = policy.normalize(states)
    own_obs = obs
    if normalizers is not None:
        own_obs = torch.as_tensor(np.concatenate(
            [n(s.states) for n, s in zip(normalizers, samples, strict=True)]), dtype=dtype)
    omega = torch.as_tensor(np.concatenate([s.weights for s in samples]), dtype=dtype)
    owner = torch.as_tensor(np.repeat(np.arange(len(samples)), [len(s.weights) for s in samples]))
    with torch.no_grad():
        u_own = policy.actions_own(torch.as_tensor(thetas, dtype=dtype)[owner], own_obs)
        u_center = policy.actions(torch.as_tensor(center, dtype=dtype), obs)
        diff = (ensemble.q_mean(obs, u_own) - ensemble.q_mean(obs, u_center)) * omega  # K x b
        return torch.zeros(ensemble.critics, len(samples), dtype=dtype).index_add_(1, owner, diff)


def critic_weights(y: np.ndarray, predictions: np.ndarray, center_return: float,
                   rule: Aggregation, score: CriticScore = "anchored") -> np.ndarray:
    """w over the K critics from their window predictions (`K x n`) of the scores `y` (`n`).

    "stacked" (not the paper) fits y − Ĵ(θ) ≈ Σ_k w_k (ŷ_k − Ĵ(θ)) by non-negative least
    squares: the weights need not sum to 1, so critics whose advantages are too large are
    shrunk, and w = 0 (a flat prior mean m_θ = Ĵ(θ)) is what useless critics get. The other
    rules weigh the critics by their R² as `score` measures it (`aggregation_weights`)."""
    if rule != "stacked":
        return aggregation_weights(critic_scores(y, predictions, score), rule)
    w, _ = scipy.optimize.nnls((predictions - center_return).T, y - center_return)
    return np.asarray(w)


def fitted_aggregate(y: np.ndarray, predictions: np.ndarray, center_return: float,
                     rule: Aggregation, fit_offset: bool,
                     score: CriticScore = "anchored") -> tuple[np.ndarray, float]:
    """The weights w (`critic_weights`) and, with `fit_offset` (mean_offset=fitted, not the
    paper), the constant b that best fits y ≈ aggregated(w) + b by least squares; b = 0 without.
    For stacked, w and b are fitted jointly: NNLS on the centered advantages, then b closes the
    means, the exact minimizer over w ≥ 0 and any b."""
    if not fit_offset:
        return critic_weights(y, predictions, center_return, rule, score), 0.0
    if rule == "stacked":
        advantages, target = (predictions - center_return).T, y - center_return
        mean_advantage = advantages.mean(0)
        w, _ = scipy.optimize.nnls(advantages - mean_advantage, target - target.mean())
        return np.asarray(w), float(target.mean() - mean_advantage @ w)
    w = critic_weights(y, predictions, center_return, rule, score)
    return w, float(np.mean(y - aggregated(w, predictions, center_return, rule)))


def held_out_r_squared(y: np.ndarray, predictions: np.ndarray, center_return: float,
                       rule: Aggregation, fit_offset: bool = False,
                       score: CriticScore = "anchored") -> float:
    """R² of the aggregated prediction of each window point with the weights (and offset)
    fitted on the others (leave-one-out): the fit's own score, not inflated by fitting it."""
    n = len(y)
    if n < 3:
        return float("nan")
    held = np.empty(n)
    for i in range(n):
        keep = np.arange(n) != i
        w, b = fitted_aggregate(y[keep], predictions[:, keep], center_return, rule, fit_offset,
                                score)
        held[i] = aggregated(w, predictions[:, i : i + 1], center_return, rule, b)[0]
    return float(r_squared(y, held[None])[0])


def aggregated(weights: np.ndarray, predictions: np.ndarray, center_return: float,
               rule: Aggregation, offset: float = 0.0) -> np.ndarray:
    """Ĵ(θ) + b + Σ_k w_k (ŷ_k − Ĵ(θ)), the prediction m_θ makes with weights `w` and offset b
    (`n`); for the rules whose weights sum to 1 that is b + Σ_k w_k ŷ_k, computed so."""
    if rule not in ("stacked", "flat"):
        return offset + weights @ predictions
    return center_return + offset + weights @ (predictions - center_return)


def aggregation_weights(r2: np.ndarray, rule: Aggregation) -> np.ndarray:
    """w over the K critics: softmax(R²) (the paper), uniform mean, argmax, critic 0, or none
    (flat: all 0)."""
    if rule == "flat":
        return np.zeros(len(r2))
    if rule == "softmax":
        z = np.exp(r2 - r2.max())
        return z / z.sum()
    if rule == "mean":
        return np.full(len(r2), 1.0 / len(r2))
    w = np.zeros(len(r2))
    w[int(np.argmax(r2)) if rule == "max" else 0] = 1.0
    return w
