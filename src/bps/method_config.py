"""The methods' sections of the configuration: local Bayesian optimization (`bo`, read by MPD,
GIBO and ABS), ARS (`ars`), CMA-ES (`cma`) and the deep-RL references (`deeprl`).

ABS's own section is `bps.abs_config`; `bps.config.Config` holds them all, and `bps.config`
exports every section.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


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
