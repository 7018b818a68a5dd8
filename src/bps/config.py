"""Configuration: frozen dataclasses nested by concern, validated in one place.

Here are the task's, the policy's and the run's sections and `Config`, which holds them with
the methods' sections (`bps.method_config`, `bps.abs_config`); every section is exported from
here. Field docstrings become the CLI help (tyro). Per-task defaults live in `bps.presets`,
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

from bps.abs_config import ABSConfig, Aggregation, CriticScore, TwinTarget
from bps.errors import ConfigError
from bps.method_config import ARSConfig, BOConfig, CMAESConfig, DeepRLConfig
from bps.option_ranges import check_fields

__all__ = ["ABSConfig", "ARSConfig", "Aggregation", "BOConfig", "CMAESConfig", "Config",
           "CriticScore", "DeepRLConfig", "EnvConfig", "EvalSchedule", "MethodRequirements",
           "PolicyConfig", "RunConfig", "Squash", "TwinTarget", "differences", "to_jsonable"]

EvalSchedule = Literal["screened", "all", "centers"]
"""Which candidates the runner re-evaluates for the best-so-far curve (`bps.run.reevaluation`)."""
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
class PolicyConfig:
    """The policy: a squashed linear function of the observation (or of a tanh hidden layer's
    output), stretched to the action range."""

    squash: Squash = "tanh"
    """tanh (the ABS paper) or clip to [−1, 1] (the original ARS paper's). ABS needs tanh."""
    hidden: int = 0
    """Units of a tanh hidden layer between the observation and the action (0: the linear
    policy of the paper). Its d = H·obs + H + act·H parameters start at W₁ ~ N(0, 1/obs),
    b₁ = 0, W₂ = 0, drawn from the run seed: the first action is 0, as the linear policy's."""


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
    own_networks: bool = False
    """It trains networks of its own instead of searching the policy's θ (deep RL): it takes no
    policy.hidden."""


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
        need(not requires.own_networks or self.policy.hidden == 0,
             f"{self.method} trains its own actor network (--deeprl.net-arch), so it takes no "
             f"policy.hidden (got {self.policy.hidden}); drop --policy.hidden, or give the "
             "widths of its layers with --deeprl.net-arch")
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
