"""Configuration: frozen dataclasses nested by concern, validated in one place.

Field docstrings become the CLI help (tyro). Per-task defaults live in `bps.presets`,
what each method asks of them in its registry entry (`bps.methods.registry`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated, Any, Literal, NamedTuple

import tyro

from bps.errors import ConfigError
from bps.option_ranges import check_fields

Aggregation = Literal["softmax", "mean", "max", "single"]
"""How ABS weights its critics (ALGORITHM §6)."""
TwinTarget = Literal["min", "mean"]
"""How a TD target combines a critic's twin target networks."""
Squash = Literal["tanh", "clip"]
"""What maps a linear policy's W ŝ into (−1, 1) before the rescaling to the action box."""


class FillsNewFields:
    """Unpickles a section written before some of its fields existed: they get their defaults
    (old checkpoints stay loadable when a release adds an option)."""

    def __setstate__(self, state: dict[str, Any]) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            if f.name not in state:
                state[f.name] = (f.default_factory() if f.default_factory is not dataclasses.MISSING
                                 else f.default)
        self.__dict__.update(state)


@dataclass(frozen=True)
class EnvConfig:
    """The task: a Gymnasium environment and the training objective on it."""

    env_id: str = "InvertedPendulum-v5"
    """Gymnasium id (any registered id with Box observation and action spaces)."""
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    """Keyword arguments for gymnasium.make."""
    v4_compatible: bool = False
    """Apply the paper's v4-compatible settings (Ant observation and contact cost, Walker2d
    foot friction)."""
    max_episode_steps: int = 1000
    """Episode length limit."""
    gamma: float = 0.99
    """Discount of the training objective J = Σ γ^t (r_t − survival_bonus) / reward_scale."""
    reward_scale: float = 100.0
    """Divisor of rewards in the training objective (scaled discounted returns lie in (−1, 1))."""
    survival_bonus: float = 0.0
    """Subtracted from every training reward (the original ARS paper's trick); 0 in ABS."""
    normalize_observations: bool = False
    """ARS-V2 running observation normalization (ignored by ARS, whose variant decides)."""


@dataclass(frozen=True)
class BOConfig(FillsNewFields):
    """Local Bayesian optimization (MPD, GIBO, ABS): GP, acquisition, iteration sizes."""

    sigma: float = 0.02
    """Std of the initial random design θ₀ + σ·N(0, I) and of acquisition restarts."""
    queries: int = 6
    """N: acquisition queries per iteration (1 rollout each)."""
    window: int = 21
    """n_max: the GP keeps the newest this many points."""
    center_rollouts: int = 2
    """E: rollouts of each new center."""
    lengthscale_bounds: tuple[float, float] = (0.0025, 0.05)
    """[a, b]: box of the ARD lengthscales ℓ_j (the kernel uses ℓ_j·√d)."""
    gp_restarts: int = 8
    """Random starts of the multi-start marginal-likelihood fit (the paper: 32)."""
    gp_warm_start: bool = True
    """Also start each multi-start fit from the previous fit's optimum (the paper: off). With
    8 random starts it costs ~1/4 of the paper's 32 and mostly reaches their optimum
    (BENCHMARKS.md)."""
    gp_query_fit: Literal["multistart", "warm"] = "warm"
    """How the GP is refitted after each query: by one L-BFGS-B run from the previous fit's
    optimum (~1/30 of a multi-start fit), or multi-start as at every datum (the paper). The fits
    after each new center and the initial design are always multi-start."""
    acquisition_restarts: int = 32
    """Random starts of the acquisition optimization."""
    acquisition_prune_rounds: int = 5
    """After this many objective calls only the acquisition_prune_keep best starts go on (0: all
    run to the end, the paper); 3.4x less time per query at the same value on Hopper's GPs
    (BENCHMARKS.md)."""
    acquisition_prune_keep: int = 4
    """How many acquisition starts go on after acquisition_prune_rounds."""
    acquisition_box: float = 0.1
    """Queries z = θ + u with u in [−box, box]^d."""
    mpd_step: float = 0.01
    """MPD walk: length of each step along the most probable ascent direction."""
    mpd_probability: float = 0.65
    """MPD walk: keep stepping while the ascent probability exceeds this."""
    mpd_max_steps: int = 1000
    """MPD walk: at most this many steps per iteration."""
    gibo_lr: float = 0.5
    """GIBO step: θ ← θ + lr·(μ′/‖μ′‖)⊙ℓ."""
    noise_floor: float = 1e-4
    """Lower floor of σ̂ and s in the hyperparameter boxes (deterministic returns give 0)."""


@dataclass(frozen=True)
class PolicyConfig:
    """The deterministic linear policy a = squash(W ŝ), rescaled to the action box."""

    squash: Squash = "tanh"
    """tanh (ALGORITHM §2, every method of the ABS paper) or clip to [−1, 1] (the original ARS
    paper's raw linear action, which the simulator clips; `ars-original` uses it). ABS needs
    tanh: its critics differentiate through the policy."""


@dataclass(frozen=True)
class ARSConfig:
    """Augmented Random Search (Mania et al., 2018)."""

    variant: Literal["v1", "v2", "v1-t", "v2-t"] = "v1-t"
    """v2: observation normalization; -t: update with the top_b best directions only."""
    step_size: float = 0.02
    """α."""
    noise: float = 0.02
    """σ of the perturbations θ ± σδ."""
    directions: int = 3
    """Directions δ per iteration (2 rollouts each)."""
    top_b: int = 2
    """b: directions kept by max(r⁺, r⁻) (variants with -t; else all)."""


@dataclass(frozen=True)
class ABSConfig:
    """ABS: the advantage mean function and its critic ensemble (ALGORITHM §5–6, §10).

    The defaults are the CPU preset (BENCHMARKS.md gives the evidence); `abs-paper-budget`
    restores the paper's width, batch and TD-step budget."""

    mode: Literal["paper", "released"] = "paper"
    """paper: as the paper describes. released: the released code's behaviour (B1: GP
    hyperparameters fitted as if the mean were its window average; B2: the worst critic is never
    re-initialized; B4: uniform aggregation), overriding aggregation and reset_worst."""
    aggregation: Aggregation = "softmax"
    """Critic weights: softmax of R² (the paper), uniform mean, the best critic, or critic 0."""
    reset_worst: bool = True
    """At each new center, re-initialize the critic with the worst R² if it is negative."""
    critics: int = 5
    """K independent twin critics (2K networks)."""
    hidden: int = 64
    """Width of the critics' two hidden layers (the paper: 256)."""
    dropout: float = 0.01
    """Dropout rate of the hidden layers."""
    critic_lr: float = 3e-4
    """Adam learning rate of the critics."""
    batch_size: int = 64
    """TD minibatch per critic (the paper: 256)."""
    tau: float = 0.005
    """Polyak factor of the target networks (the paper: 0.005). 1 makes every update a hard
    copy of the online networks: with target_every = M, fitted-Q-evaluation rounds of M steps."""
    target_every: int = 2
    """Polyak update every this many TD steps (the paper: 2)."""
    twin_target: TwinTarget = "min"
    """How a TD target combines the twin target networks at (s', π_θ(s')): their minimum (the
    paper, TD3's clipped double Q) or their mean (no underestimation bias; π_θ is fixed here, so
    there is no maximization bias for the minimum to offset)."""
    td_steps_first: int = 200
    """TD steps of the first critic fit (the paper: 1,000)."""
    td_steps_center: int = 200
    """TD steps after each new center (the paper: 10,000)."""
    td_steps_query: int = 20
    """TD steps after each query (the paper: 5,000)."""
    max_states: int = 256
    """States kept per policy for the advantage mean and R², sampled ∝ γ^t (0: all)."""
    replay_capacity: int = 1_000_000
    """Replay buffer capacity (transitions)."""
    step_lr: float = 0.0025
    """ABS step Δ = lr·Σ′⁻¹μ′, capped so that mean|Δ| ≤ the upper lengthscale bound."""
    threads: int = 1
    """Torch threads for critic work (0: torch's default). One is as fast at the CPU preset's
    size and never thrashes when runs share the cores (BENCHMARKS.md)."""
    minibatch_indices: Literal["numpy", "torch"] = "numpy"
    """Who draws the TD minibatches' replay indices: the run's NumPy generator (`abs-cpu-v1`'s
    numbers) or the ensemble's own torch generator (no per-step NumPy round trip). Either is
    uniform sampling with replacement, as in the paper."""
    recent_fraction: float = 0.0
    """Share of each TD minibatch drawn from the `recent_transitions` newest transitions (those
    of the current center and its nearby queries) instead of the whole buffer. The paper: 0
    (uniform replay). Needs minibatch_indices=torch."""
    recent_transitions: int = 50_000
    """How many of the newest transitions count as recent (recent_fraction)."""
    center_return_fraction: float = 0.0
    """Share of each TD minibatch taken from the current center's own rollouts with Monte-Carlo
    targets Σ_t' γ^(t'−t) r/scale, bootstrapped by the target networks only where an episode was
    truncated: an unbiased target for Q^{π_θ} on the policy's own (deterministic) actions, which
    carries the return along the center's states without waiting for TD to propagate it. The
    paper: 0 (one-step TD only). Needs minibatch_indices=torch."""
    reset_grace: int = 0
    """A critic re-initialized at a center is not judged by the reset rule at the next
    `reset_grace` centers, so a fresh critic gets a fair trial (the worst of the others is reset
    instead). The paper: 0 (the worst critic is judged, and reset if R² < 0, at every center)."""
    validation_states: int = 0
    """States per window policy used for the R² validation (a sub-sample of the max_states kept,
    ∝ γ^t, unbiased); 0: all of them (the paper: every state)."""


@dataclass(frozen=True)
class RunConfig(FillsNewFields):
    """The run: budget, seed, output, parallelism, evaluation, checkpoints."""

    seed: int = 0
    """Run seed; every episode seed derives from it."""
    episodes: int = 1000
    """Budget of learning episodes (every one counts, the initial design included)."""
    out: Path | None = None
    """Run folder (default: runs/METHOD-TASK-sSEED)."""
    workers: int = 0
    """Rollout worker processes; 0: one per core, 1: serial in this process."""
    eval_episodes: int = 5
    """Fresh episodes to re-evaluate each candidate (not counted in the budget)."""
    eval_candidates: Literal["all", "promising", "centers"] = "all"
    """Which candidates get fresh episodes for the best-so-far curve: every center and query
    (the paper), the center and the queries whose learning return is within eval_margin of the
    best so far, or only centers (cheapest; not the paper's metric)."""
    eval_margin: float = 0.25
    """"promising": re-evaluate a query whose learning return (or objective) is at least
    (1 − margin)·best so far."""
    checkpoint_every: int = 5
    """Write a checkpoint every this many iterations (and on SIGTERM / Ctrl-C)."""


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
    env: EnvConfig = EnvConfig()
    policy: PolicyConfig = PolicyConfig()
    bo: BOConfig = BOConfig()
    ars: ARSConfig = ARSConfig()
    abs: ABSConfig = ABSConfig()
    run: Annotated[RunConfig, tyro.conf.OmitArgPrefixes] = RunConfig()

    def replace(self, **sections: Any) -> Config:
        return dataclasses.replace(self, **sections)

    def __setstate__(self, state: dict[str, Any]) -> None:
        """Unpickle, giving sections added since the checkpoint was written their defaults."""
        for f in dataclasses.fields(self):
            if f.name not in state and f.default is not dataclasses.MISSING:
                state[f.name] = f.default
        self.__dict__.update(state)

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
        c = config.abs
        need(c.recent_fraction + c.center_return_fraction <= 1,
             "abs.recent_fraction and abs.center_return_fraction must sum to at most 1, got "
             f"{c.recent_fraction} and {c.center_return_fraction}")
        need(c.minibatch_indices == "torch" or c.recent_fraction == c.center_return_fraction == 0,
             "abs.recent_fraction and abs.center_return_fraction need "
             "--abs.minibatch-indices torch (the numpy path keeps the old numbers)")
        need(not requires.differentiable_squash or self.policy.squash == "tanh",
             f"{self.method} needs policy.squash=tanh (got {self.policy.squash!r}): its critics "
             "differentiate through the policy, and a clipped action has no gradient where it "
             "clips; drop --policy.squash")
        if requires.initial_design:
            first = b.center_rollouts + b.window - 1
            need(r.episodes >= first,
                 f"run.episodes={r.episodes} is below the initial design of {self.method} "
                 f"(bo.center_rollouts + bo.window − 1 = {first}); raise run.episodes")
        if problems:
            raise ConfigError("Invalid configuration: " + "; ".join(problems) + ".")
        return config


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
