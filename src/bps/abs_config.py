"""ABS's section of the configuration (`abs`): its critics, how they are trained, scored,
weighted and reset, and its step. `bps.config.Config` holds it, and `bps.config` exports it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Aggregation = Literal["softmax", "mean", "max", "single", "stacked", "flat"]
"""How ABS weights its critics (ALGORITHM §6)."""
TwinTarget = Literal["min", "mean"]
"""How a TD target combines a critic's twin target networks."""
CriticScore = Literal["anchored", "offset", "affine"]
"""What a critic's R² on the window measures when ABS judges it (`bps.critics.validation`)."""


@dataclass(frozen=True)
class ABSConfig:
    """ABS: learned value estimates (critics) that give the model its prior guess of the score.
    Sized for a CPU (BENCHMARKS.md); the method abs-paper-budget has the paper's sizes."""

    mode: Literal["paper", "released"] = "paper"
    """paper: as the paper describes it; released: as the authors' code behaves (docs/method.md).
    released overrides --abs.aggregation and --abs.reset-worst."""
    aggregation: Aggregation = "softmax"
    """Combine the critics weighted by how well each predicts measured scores (softmax of R²,
    the paper), equally, or take the best one or only the first; or stacked (not the paper):
    the non-negative weights that best predict the window's scores by least squares, which
    shrink critics whose predicted differences are too large (down to a flat prior mean); or
    flat (an ablation, not the paper): all weights 0, so m_θ = Ĵ(θ) and ABS steps on the data
    alone, as MPD's model sees it (the critics are still trained and scored)."""
    weight_gate: Literal["off", "held-out"] = "off"
    """held-out (not the paper): use the critics only while they predict the window's scores
    better than its mean, held out: whenever the aggregated prediction's leave-one-out R² (each
    point predicted by weights fitted without it) is ≤ gate_r2, every weight is set to 0, a
    flat prior mean m_θ = Ĵ(θ) as in the flat ablation (with mean_offset=fitted: the window's
    mean score; the critics are still trained, scored and reset as before, and come back once
    they pass; a window too small to hold a point out has no held-out R² and is gated). off:
    the paper (always weighted)."""
    gate_r2: float = 0.0
    """weight_gate=held-out: the held-out R² the critics must pass to keep their weights. 0 is
    what the GP's constant mean already scores on the window (about, held out)."""
    mean_offset: Literal["none", "fitted"] = "none"
    """none (the paper): the prior mean passes through the center's measured return,
    m_θ(θ) = Ĵ(θ), the mean of its E rollouts. fitted (not the paper): add the constant b that,
    with the weights, best fits the window's scores by least squares (for stacked, jointly with
    the weights), so m_θ(θ) = Ĵ(θ) + b: the prior mean is no longer pinned to E noisy episodes
    and to the current center's level when the window's older policies score lower. The
    critics' advantages, hence ∇m_θ, are unchanged; R² is scored with b."""
    gated_offset: Literal["fitted", "none"] = "fitted"
    """weight_gate=held-out with mean_offset=fitted: the flat prior mean while the gate is
    closed. fitted: through the window's mean score, Ĵ(θ) + b with b the mean residual. none:
    m_θ = Ĵ(θ), the flat ablation's mean, as without an offset; the offset is then used only
    while the critics keep their weights (neither is the paper, which has no gate). R² and
    the gate's decision are scored with b either way. Without the offset or without the gate
    there is no closed gate's offset to drop, and none changes nothing (it is accepted there,
    because `abs` sets it on InvertedPendulum and `--abs.mean-offset none` must still work)."""
    reset_worst: bool = True
    """At each new current policy, restart the worst critic if it is worse than a constant."""
    critics: int = 5
    """Independent critics, two networks each [K]."""
    hidden: int = 64
    """Width of the critics' two hidden layers (the paper: 256)."""
    dropout: float = 0.01
    """Dropout rate of the hidden layers."""
    critic_lr: float = 3e-4
    """Learning rate of the critics (Adam)."""
    batch_size: int = 64
    """Transitions per training step of each critic (the paper: 256)."""
    tau: float = 0.005
    """How fast the slow copies of the critics (target networks) follow them [τ] (the paper:
    0.005). 1 makes every update a hard copy: with target_every = M, fitted-Q rounds of M steps."""
    target_every: int = 2
    """Update the slow copies every this many training steps (the paper: 2)."""
    twin_target: TwinTarget = "min"
    """Training targets take the minimum of a critic's two slow copies (the paper, as TD3) or
    their mean (no underestimation; the policy is fixed, so nothing overestimates)."""
    td_steps_first: int = 200
    """Training steps of the first fit (the paper: 1,000)."""
    td_steps_center: int = 200
    """Training steps after each new current policy (the paper: 10,000)."""
    td_steps_query: int = 20
    """Training steps for each policy tried (the paper: 5,000), spent when query_training
    says."""
    query_training: Literal["each-query", "last-query"] = "each-query"
    """When the critics take the training steps of an iteration's queries: after each query
    (the paper), or all after the last query, before the step. With last-query the critics stay
    fixed between the queries, so each policy's predictions are computed once, not again after
    every datum (the weights still follow every new datum's R²), and the step still sees
    critics trained on the iteration's queries: the same TD steps, ~30% less time per Hopper
    iteration, but in the learning guard it learned less (`abs-fast`, docs/findings.md)."""
    max_states: int = 256
    """States per episode used to compare policies with the critics (0: all)."""
    replay_capacity: int = 1_000_000
    """Transitions kept for training the critics."""
    step_lr: float = 0.0025
    """Step size of the current policy along the most probable uphill direction [lr]."""
    acquisition_mean: Literal["advantage", "flat"] = "advantage"
    """The prior mean the acquisition sees when it picks the queries: the advantage mean (the
    paper; ∇m enters μ′), or the same GP's mean frozen at m(θ), flat as in MPD, so the critics
    shape only the GP's fit and the step (a diagnostic, not the paper: it tells whether the
    critics act on a run through the queries they pick)."""
    step_cap: float = 1.0
    """The largest step, as mean_j |Δ_j| in units of the upper lengthscale bound b: a longer
    step is rescaled to it (the paper: 1, a step of b). Δ = lr·Σ′⁻¹μ′ grows as the GP grows
    sure of the gradient. Capped steps lose against half their length with common seeds
    (docs/findings.md); on Hopper abs-critic-v6 capped 32–71 % of its steps, `abs-gated` 21–50 %.
    Half the cap released a stalled Hopper seed and stalled two others (docs/findings.md).
    Not the paper below 1."""
    threads: int = 1
    """Threads for the critics (0: torch's default; 1 is as fast here, see BENCHMARKS.md)."""
    minibatch_indices: Literal["numpy", "torch"] = "numpy"
    """Who draws the TD minibatches' replay indices: the run's NumPy generator (`abs`'s
    numbers) or the ensemble's own torch generator (no per-step NumPy round trip). Either is
    uniform sampling with replacement, as in the paper."""
    recent_fraction: float = 0.0
    """Share of each TD minibatch drawn from the `recent_transitions` newest transitions (those
    of the current center and its nearby queries) instead of the whole buffer. The paper: 0
    (uniform replay). Needs minibatch_indices=torch."""
    recent_transitions: int = 50_000
    """How many of the newest transitions count as recent (recent_fraction), with
    recent_rows=newest."""
    recent_rows: Literal["newest", "window"] = "newest"
    """What counts as recent (recent_fraction): the `recent_transitions` newest transitions, or
    the window's: the episodes of the last --bo.window data, which the GP and the R² validation
    see (the newest transitions too, however many they are; not the paper). With
    recent_fraction = 1 every TD minibatch comes from the window's own episodes, whose Bellman
    residuals the window R² sums: on four Swimmer checkpoints at 2,000 TD steps of 256 that lifted
    the median aggregate R² from 0.39 to 0.54 (docs/findings.md)."""
    center_return_fraction: float = 0.0
    """Share of each TD minibatch taken from the current center's own rollouts with Monte-Carlo
    targets Σ_t' γ^(t'−t) r/scale, bootstrapped by the target networks only where an episode was
    truncated: an unbiased target for Q^{π_θ} on the policy's own (deterministic) actions, which
    carries the return along the center's states without waiting for TD to propagate it. The
    paper: 0 (one-step TD only). Needs minibatch_indices=torch."""
    reset_count: int = 1
    """How many critics the reset rule may re-initialize at each new center: the worst ones
    whose R² < 0, up to this many (the paper: 1, the worst). More resets mean more critics
    trained afresh for the current center alone, fewer that carry over from earlier ones.
    Measured (docs/findings.md): 2 lifted Hopper's held-out R² on 2 of 3 seeds and left
    Swimmer's unchanged; with no reset at all Swimmer's R² fell."""
    critic_score: CriticScore = "anchored"
    """What each critic's R² on the window measures, for the reset rule and the R²-weighted
    rules (softmax, max): anchored (the paper): its prediction Ĵ(θ) + A_k(x) as it is, pinned at
    the center's measured return; offset (not the paper): with its own best constant added, as
    mean_offset=fitted adds one to the aggregate, so a critic right up to a constant scores as
    right; affine (not the paper): with its own best constant and scale, signed: the squared
    correlation of its predictions with the scores, negative when they point the wrong way
    (stacked weights rescale each critic, so one whose advantages are 5× too large is as useful
    as an exact one). critics/r2_k stays the anchored R² (the paper's); the scores the rules use
    are logged as critics/score_k. Measured with stacked weights: neither lifts the window R²
    (docs/findings.md)."""
    validation_states: int = 0
    """States per window policy used for the R² validation (a sub-sample of the max_states kept,
    ∝ γ^t, unbiased); 0: all of them (the paper: every state). 64 scores the critics 4× cheaper
    than 256 with R² unchanged within noise on saved checkpoints (BENCHMARKS.md)."""
    window_normalizer: Literal["current", "measured"] = "current"
    """Which observation normalizer turns a window policy's θ into the controller whose return
    the critics predict for R²: today's (as the GP sees every θ), or the one it was played
    under (measured; not the paper). On tasks with normalization (Hopper) the window's older
    returns were measured under earlier normalizers, so with `current` even exact critics are
    scored against returns of other controllers (docs/findings.md)."""
