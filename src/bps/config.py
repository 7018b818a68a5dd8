"""Configuration: frozen dataclasses nested by concern, validated in one place.

Field docstrings become the CLI help (tyro). Per-task defaults live in `bps.presets`,
what each method asks of them in its registry entry (`bps.methods.registry`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Collection
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, NamedTuple

import tyro

from bps.errors import ConfigError
from bps.option_ranges import check_fields

Aggregation = Literal["softmax", "mean", "max", "single", "stacked", "flat"]
"""How ABS weights its critics (ALGORITHM §6)."""
TwinTarget = Literal["min", "mean"]
"""How a TD target combines a critic's twin target networks."""
EvalSchedule = Literal["screened", "all", "centers"]
"""Which candidates the runner re-evaluates for the best-so-far curve (`bps.run.reevaluation`)."""
CriticScore = Literal["anchored", "offset", "affine"]
"""What a critic's R² on the window measures when ABS judges it (`bps.critics.validation`)."""
Squash = Literal["tanh", "clip"]
"""What maps a linear policy's W ŝ into (−1, 1) before the rescaling to the action box."""


@dataclass(frozen=True)
class EnvConfig:
    """The task: which environment, and the score that learning maximizes on it."""

    env_id: str = "InvertedPendulum-v5"
    """Gymnasium id of the environment (any id with continuous observations and actions)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for gymnasium.make."""
    v4_compatible: bool = False
    """Make v5 behave like the paper's v4 (Ant: 27-number observation, no contact cost;
    Walker2d: the old foot friction)."""
    max_episode_steps: int = 1000
    """Longest episode, in steps."""
    gamma: float = 0.99
    """Discount factor of the score that learning maximizes: later rewards count less [γ]."""
    reward_scale: float = 100.0
    """Rewards are divided by this in the learning score, so that scores lie in about (−1, 1)."""
    survival_bonus: float = 0.0
    """Subtracted from every reward while learning (the original ARS paper's); 0 in ABS's."""
    normalize_observations: bool = False
    """Standardize observations by their running mean and spread (for ARS, its variant decides)."""
    action_noise: float = 0.0
    """Gaussian noise on every applied action, in units of the action box's half-width, before
    clipping to the box: a noisy world (0: none; drawn from each episode's seed)."""
    observation_noise: float = 0.0
    """Gaussian noise on every observation the policy sees (0: none; drawn from each episode's
    seed)."""
    reset_noise_scale: float | None = None
    """Spread of the initial state, passed to Gymnasium's MuJoCo tasks as their own
    reset_noise_scale (None: the task's default)."""


@dataclass(frozen=True)
class BOConfig:
    """Local Bayesian optimization (MPD, GIBO, ABS): the model of the score, the choice of the
    policies to try, and the moves of the current policy."""

    sigma: float = 0.02
    """Spread of the first random policies and of the search starts [σ]."""
    queries: int = 6
    """Policies tried per iteration to learn the uphill direction, one episode each [N]."""
    window: int = 21
    """The model remembers the newest this many tried policies [n_max]."""
    center_rollouts: int = 2
    """Episodes of each new current policy [E]."""
    lengthscale_bounds: tuple[float, float] = (0.0025, 0.05)
    """Range of the model's length scales: how far apart two policies may score alike [a, b]."""
    gp_restarts: int = 8
    """Random starts when fitting the model's settings to the data (the paper: 32)."""
    gp_warm_start: bool = True
    """Also start each fit from the last fit's result (the paper: off); with 8 random starts
    this costs a quarter of the paper's 32 and mostly finds the same fit (BENCHMARKS.md)."""
    gp_query_fit: Literal["multistart", "warm"] = "warm"
    """Refit after each query once from the last fit (warm: ~1/30 of the time) or from every
    start (the paper). Fits after a new current policy always use every start."""
    acquisition_restarts: int = 32
    """Random starts when searching for the next policy to try."""
    common_random_numbers: bool = False
    """Play each query (and iteration 0's random policies) from the reset seeds of the
    iteration's current policy, so that their differences are not buried in the noise of the
    initial state (not the paper; off by default)."""
    acquisition_prune_rounds: int = 5
    """After this many steps of the search only the best --bo.acquisition-prune-keep starts go
    on (0: all, the paper); 3.4x less time per query on Hopper (BENCHMARKS.md)."""
    acquisition_prune_keep: int = 4
    """Search starts that go on after --bo.acquisition-prune-rounds."""
    acquisition_box: float = 0.1
    """Policies tried differ from the current one by at most this per parameter."""
    mpd_step: float = 0.01
    """MPD: length of each step along the most probable ascent direction."""
    mpd_probability: float = 0.65
    """MPD: keep stepping while the probability of going uphill exceeds this."""
    mpd_max_steps: int = 1000
    """MPD: at most this many steps per iteration."""
    gibo_lr: float = 0.5
    """GIBO: step size along the estimated gradient's direction [lr]."""
    noise_floor: float = 1e-4
    """Smallest noise and signal size the model may assume (deterministic tasks would give 0)."""
    take_back: float = 0.0
    """Go back to the last kept center when the new one's measured objective (the mean of its E
    rollouts) falls more than this many standard errors below the kept center's; the
    fallen center's rollouts stay in the window as data, and ABS's next step is capped at half
    the length for each take-back in a row. The standard error of the fall is σ̂·√(2/E), σ̂
    the window's mean center-rollout spread. 0: off, every step is kept (the paper; MPD and
    GIBO too). Not the paper: v6's stalled Hopper seeds fell after capped steps and never
    came back (docs/findings.md)."""
    take_back_limit: int = 1
    """--bo.take-back: at most this many take-backs in a row; the center after them is kept
    whatever it measures. The kept center's measurement ages: a lucky one stays the bar, and
    with observation normalization the same θ is another policy under the updated normalizer
    (without the limit, Hopper gave up 37 of 50 centers, and its steps shrank to 0)."""
    take_back_recheck: bool = False
    """--bo.take-back: before a fallen center is given up, play the last kept center E more times
    (learning episodes, under the current normalizer) and judge the fallen one against that
    fresh measurement, which then is the kept center's; the window keeps both. Not the paper:
    it answers the aging of the kept measurement that take_back_limit only bounds (0.1.0:
    Hopper seed 1 of abs-critic-v8 fell from 0.42 to 0.05 on the center after a take-back and
    never came back)."""


@dataclass(frozen=True)
class PolicyConfig:
    """The policy: a squashed linear function of the observation, stretched to the action range."""

    squash: Squash = "tanh"
    """tanh (the ABS paper) or clip to [−1, 1] (the original ARS paper's). ABS needs tanh."""


@dataclass(frozen=True)
class ARSConfig:
    """Augmented Random Search: tries opposite random changes and steps towards the better ones."""

    variant: Literal["v1", "v2", "v1-t", "v2-t"] = "v1-t"
    """v2: standardize observations; -t: step along the best directions only (--ars.top-b)."""
    step_size: float = 0.02
    """Step size [α]."""
    noise: float = 0.02
    """Size of the random changes tried [σ]."""
    directions: int = 3
    """Random directions per iteration, two episodes each (one per sign)."""
    top_b: int = 2
    """Directions kept for the step, the best-scoring ones (variants with -t) [b]."""


@dataclass(frozen=True)
class CMAESConfig:
    """CMA-ES (pycma): samples a population around the mean of its search distribution and
    moves the mean, the step size and the covariance towards the better candidates."""

    sigma0: float = 0.02
    """Initial step size: the first candidates are θ₀ + σ₀·N(0, I); the task presets set it to
    ARS's exploration noise σ [σ₀]."""
    popsize: int = 0
    """Candidates per generation, one learning episode each; 0: pycma's default
    4 + ⌊3 ln d⌋ [λ]."""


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
    td_samples_per_transition: float = 0.0
    """0 (the paper): each datum buys the fixed td_steps_center or td_steps_query. > 0 (not the
    paper): every datum after the first fit buys ceil(this × its transitions / batch_size) TD
    steps, an update-to-data ratio counted in sampled transitions: the critics' training then
    grows with what was simulated, so it costs about the same multiple of the simulation on a
    task of 1,000-step episodes (Swimmer) as on one whose episodes end early (Hopper), and it
    grows as a Hopper policy learns to stay up. `abs-gated`'s fixed steps are about 2 on Swimmer and
    3–12 on Hopper, less as its episodes lengthen."""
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
    reset_grace: int = 0
    """A critic re-initialized at a center is not judged by the reset rule at the next
    `reset_grace` centers, so a fresh critic gets a fair trial (the worst of the others is reset
    instead). The paper: 0 (the worst critic is judged, and reset if R² < 0, at every center)."""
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


@dataclass(frozen=True)
class DeepRLConfig:
    """The deep-RL references (sac, td3): Stable-Baselines3's settings, with rl-zoo's tuned values
    on the tasks where it has them (`bps.methods.zoo`), and how often the actor is measured."""

    iteration_episodes: int = 10
    """Learning episodes per iteration; after each iteration the deterministic actor is the
    center, measured on --eval-episodes fresh episodes for the best-so-far curve."""
    learning_rate: float = 3e-4
    """Adam's step size for the actor and the critics (and SAC's entropy coefficient)."""
    buffer_size: int = 1_000_000
    """Transitions kept in the replay buffer."""
    learning_starts: int = 100
    """Environment steps of uniformly random actions before the first gradient step."""
    batch_size: int = 256
    """Transitions per gradient step."""
    tau: float = 0.005
    """How fast the target networks follow the critics (Polyak averaging) [τ]."""
    gamma: float = 0.99
    """Discount of the critics' TD targets (the task's --env.gamma only scores the measured
    episodes) [γ]."""
    gradient_steps: int = 1
    """Gradient steps after each environment step."""
    net_arch: tuple[int, ...] = (256, 256)
    """Widths of the hidden layers of the actor and of each critic."""
    ent_coef: str = "auto"
    """SAC: the entropy coefficient α, a number, or auto (learned, starting at 1) or auto_X
    (learned, starting at X)."""
    action_noise: float = 0.1
    """TD3: standard deviation of the Gaussian noise added to the actor's action (in the
    action box scaled to [−1, 1]) while learning; 0: none."""
    policy_delay: int = 2
    """TD3: critic updates per actor (and target) update."""
    target_policy_noise: float = 0.2
    """TD3: standard deviation of the noise on the target action (target policy smoothing)."""
    target_noise_clip: float = 0.5
    """TD3: the target action noise is clipped to ± this."""
    threads: int = 1
    """Threads for the networks (0: torch's default)."""


@dataclass(frozen=True)
class RunConfig:
    """The run: budget, seed, output folder, parallel episodes, evaluation, checkpoints."""

    seed: int = 0
    """Seed of the run; every episode's seed is derived from it."""
    episodes: int = 1000
    """Budget of learning episodes (every one counts, the first random ones included)."""
    out: Path | None = None
    """Run folder (default: runs/METHOD-TASK-sSEED)."""
    workers: int = 0
    """Processes that play episodes; 0: one per core, 1: all in this process."""
    eval_episodes: int = 5
    """Fresh episodes measuring each policy tried, for the best-so-far curve (not in the budget)."""
    eval_candidates: EvalSchedule = "screened"
    """Which policies tried get fresh episodes for the best-so-far curve: every one (all: the
    paper), the center and those tried that could still beat the best so far, one episode
    first (screened: never above the paper's curve; `bps.run.reevaluation`), or the centers
    only (not the paper's metric)."""
    eval_z: float = 2.0
    """screened: a tried policy is dropped once its fresh mean lies more than z predictive
    standard deviations below the best so far (it would have beaten it with probability at
    most Φ(−z))."""
    checkpoint_every: int = 5
    """Write a checkpoint every this many iterations (and on SIGTERM / Ctrl-C)."""
    tensorboard: bool = False
    """Also write the metrics as TensorBoard scalars to RUN_DIR/tensorboard (extra: tensorboard)."""
    init_policy: Path | None = None
    """Start from this policy instead of θ₀ = 0, with its observation normalizer: a run folder
    (its best policy), a policy .npz of one, or a `bps export` .npz or .json of the same task."""
    episode_timeout: float = 600.0
    """Longest wall-clock time of one episode, in seconds: an environment that hangs in step or
    reset stops the run with an error, its last checkpoint kept (0: no limit)."""
    target_return: float | None = None
    """Stop before the budget once the best-so-far return reaches this, as a finished run (for
    example a task's Gymnasium reward_threshold: 950 on InvertedPendulum). The check comes between
    iterations, on the measured best so far, so the stop is the same on every machine."""


class MethodRequirements(NamedTuple):
    """What a method asks of the rest of the configuration; each registered method declares
    its own (`bps.methods.registry`), and `Config.validate` checks them, so a newly registered
    method is validated without being named here."""

    differentiable_squash: bool = False
    """Its critics differentiate through the policy: policy.squash must be tanh."""
    initial_design: bool = False
    """Iteration 0 plays E center rollouts and n_max − 1 random design points (local BO): the
    budget must hold them."""


@dataclass(frozen=True)
class Config:
    """Everything a run needs. Build one with `bps.configure.make_config(method, task)`."""

    method: tyro.conf.Suppress[str] = "mpd"
    """Registered method name (see `bps list`)."""
    task: tyro.conf.Suppress[str] = "inverted-pendulum"
    """Task preset name or Gymnasium id."""
    variant: tyro.conf.Suppress[str | None] = None
    """The variant file's name when the run comes from one (`bps.variants`), else None."""
    env: EnvConfig = EnvConfig()
    policy: PolicyConfig = PolicyConfig()
    bo: BOConfig = BOConfig()
    ars: ARSConfig = ARSConfig()
    abs: ABSConfig = ABSConfig()
    deeprl: DeepRLConfig = DeepRLConfig()
    cma: CMAESConfig = CMAESConfig()
    run: Annotated[RunConfig, tyro.conf.OmitArgPrefixes] = RunConfig()

    def replace(self, **sections: Any) -> Config:
        return dataclasses.replace(self, **sections)

    @property
    def label(self) -> str:
        """What names the run in folders, tables and figures: its variant, else its method."""
        return self.variant or self.method

    def validate(self, requires: MethodRequirements) -> Config:
        """Raise ConfigError naming the fields (and their flags) if an option is out of its range
        (`bps.option_ranges`), the options are inconsistent, or they do not meet what the method
        `requires` (its registry entry's `requires`); else the config, with paths given as text
        made Paths."""
        config, problems = check_fields(self)
        if problems:  # cross-field checks assume well-typed values
            raise ConfigError("Invalid configuration: " + "; ".join(problems) + ".")
        b, a, r = config.bo, config.ars, config.run

        def need(ok: bool, message: str) -> None:
            if not ok:
                problems.append(message)

        lo, hi = b.lengthscale_bounds
        need(0 < lo <= hi, f"bo.lengthscale_bounds must satisfy 0 < a ≤ b, got {b.lengthscale_bounds}")
        need(b.window >= b.queries + 1,
             f"bo.window (n_max={b.window}) must hold at least one iteration "
             f"(bo.queries + 1 = {b.queries + 1}); the paper uses 3·(N+1)")
        need(a.top_b <= a.directions,
             f"ars.top_b must lie in [1, ars.directions={a.directions}], got {a.top_b}")
        need(config.cma.popsize != 1,
             "cma.popsize (--cma.popsize) must be 0 (pycma's default 4 + ⌊3 ln d⌋) or at least "
             "2: CMA-ES recombines the better half of its candidates, got 1")
        need(not b.take_back_recheck or b.take_back > 0,
             "bo.take_back_recheck plays the kept center again before a fallen one is given up, "
             "so it needs --bo.take-back κ > 0 (e.g. 2)")
        c = config.abs
        need(c.recent_fraction + c.center_return_fraction <= 1,
             "abs.recent_fraction and abs.center_return_fraction must sum to at most 1, got "
             f"{c.recent_fraction} and {c.center_return_fraction}")
        need(c.minibatch_indices == "torch" or c.recent_fraction == c.center_return_fraction == 0,
             "abs.recent_fraction and abs.center_return_fraction need "
             "--abs.minibatch-indices torch (the numpy path keeps the old numbers)")
        need(c.recent_rows == "newest" or c.recent_fraction > 0,
             "abs.recent_rows=window says which transitions are recent, so it needs "
             "--abs.recent-fraction > 0 (1: every TD minibatch from the window's episodes)")
        need(not requires.differentiable_squash or self.policy.squash == "tanh",
             f"{self.method} needs policy.squash=tanh (got {self.policy.squash!r}): its critics "
             "differentiate through the policy, and a clipped action has no gradient where it "
             "clips; drop --policy.squash")
        need(_is_entropy_coefficient(config.deeprl.ent_coef),
             f"deeprl.ent_coef must be a number > 0, auto or auto_X with X > 0, got "
             f"{config.deeprl.ent_coef!r}")
        if requires.initial_design:
            first = b.center_rollouts + b.window - 1
            need(r.episodes >= first,
                 f"run.episodes={r.episodes} is below the initial design of {self.method} "
                 f"(bo.center_rollouts + bo.window − 1 = {first}); raise run.episodes")
        if problems:
            raise ConfigError("Invalid configuration: " + "; ".join(problems) + ".")
        return config


def _is_entropy_coefficient(text: str) -> bool:
    """SAC's ent_coef: a positive number, "auto", or "auto_X" with X a positive number."""
    if text == "auto":
        return True
    try:
        value = float(text.removeprefix("auto_"))
    except ValueError:
        return False
    return math.isfinite(value) and value > 0
def differences(a: Config, b: Config, ignore: Collection[str] = ()) -> list[str]:
    """'name: a's value vs b's' for every field in which `a` and `b` differ (`method`, `task`, and
    `section.field` for the sections' fields), apart from the names in `ignore`."""
    found = []
    for f in dataclasses.fields(Config):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if dataclasses.is_dataclass(x):
            pairs = [(f"{f.name}.{g.name}", getattr(x, g.name), getattr(y, g.name))
                     for g in dataclasses.fields(x)]
        else:
            pairs = [(f.name, x, y)]
        found += [f"{name}: {p!r} vs {q!r}" for name, p, q in pairs
                  if name not in ignore and p != q]
    return found


def to_jsonable(obj: Any) -> Any:
    """Dataclasses, paths and tuples as plain JSON values (for config.json)."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Path):
        return str(obj)
    return obj
