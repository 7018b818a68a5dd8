"""Registered methods: the name on the command line, the class, its preset adaptation and its
traits. Validation, the CLI, the report and the registry-parametrized tests read the traits, so
a method registered here needs no other place to know its name."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from bps.config import Config, MethodRequirements, PolicyConfig
from bps.errors import ConfigError

if TYPE_CHECKING:
    from bps.envs.make import EnvSpec
    from bps.methods.base import Method
    from bps.policies.linear import LinearPolicy
    from bps.presets import TaskPreset


def _same(config: Config, preset: TaskPreset) -> Config:
    return config


@dataclass(frozen=True, kw_only=True)
class MethodSpec:
    name: str
    summary: str
    """One line for `bps list`."""
    factory: Callable[[], type[Method]]
    """Imports the class only when a run needs it (torch is slow to import)."""
    adapt: Callable[[Config, TaskPreset], Config] = _same
    """The method's changes to the task's configuration (it reads what it needs of the preset)."""
    requires: MethodRequirements = MethodRequirements()
    """What the method asks of the configuration; `validate` checks it."""
    ablation_of: str | None = None
    """The method of which this is an ablation arm (the report's Fig. 4 plots the arms beside
    it); None for a method in its own right."""
    reference: bool = False
    """A reference from outside policy search with deterministic exploration (deep RL: SAC,
    TD3), run under the same protocol so that its curves share the axes; `bps list` marks it."""

    def build(self, config: Config, spec: EnvSpec, seed: int,
              start: LinearPolicy | None = None) -> Method:
        """The method on `spec`, from θ₀ or, given a `start` policy, from that."""
        method = self.factory()(config, spec, seed)
        if start is not None:
            method.start_at(start)
        return method

    def validate(self, config: Config) -> Config:
        """`config.validate` with this method's requirements."""
        return config.validate(self.requires)

    @property
    def has_initial_design(self) -> bool:
        return self.requires.initial_design

    @property
    def needs_differentiable_squash(self) -> bool:
        return self.requires.differentiable_squash


LOCAL_BO = MethodRequirements(initial_design=True)
"""MPD and GIBO: a local BO iteration 0 with its random design."""
LOCAL_BO_WITH_CRITICS = MethodRequirements(initial_design=True, differentiable_squash=True)
"""ABS: local BO whose critics differentiate through the policy."""
DEEP_RL = MethodRequirements(own_networks=True)
"""SAC and TD3: their own actor and critic networks, no θ of the policy searched."""


def _ars_original(config: Config, preset: TaskPreset) -> Config:
    """The original ARS paper: undiscounted return minus the survival bonus, its step sizes, and
    its raw linear action clipped to the box (not tanh)."""
    env = dataclasses.replace(config.env, gamma=1.0, reward_scale=1.0,
                              survival_bonus=preset.survival_bonus)
    return config.replace(env=env, ars=preset.ars_original or preset.ars,
                          policy=PolicyConfig(squash="clip"))


def _cma_es(config: Config, preset: TaskPreset) -> Config:
    """σ₀ = the task's ARS exploration noise σ, so that CMA-ES's first generation,
    θ₀ + σ₀·N(0, I), is drawn as ARS draws its perturbations (`bps.methods.cma_es`)."""
    return config.replace(cma=dataclasses.replace(config.cma, sigma0=preset.ars.noise))


def _abs_adapt(changes: dict[str, Any]) -> Callable[[Config, TaskPreset], Config]:
    """ABS on a task: the task's step size lr, then `changes` of ABSConfig (the same on every
    task)."""
    def adapt(config: Config, preset: TaskPreset) -> Config:
        return config.replace(abs=dataclasses.replace(config.abs, step_lr=preset.abs_lr,
                                                      **changes))

    return adapt


def _abs() -> type[Method]:
    from bps.methods.abs import ABS

    return ABS


def _mpd() -> type[Method]:
    from bps.methods.mpd import MPD

    return MPD


def _gibo() -> type[Method]:
    from bps.methods.gibo import GIBO

    return GIBO


def _ars() -> type[Method]:
    from bps.methods.ars import ARS

    return ARS


def _deeprl_adapt(algorithm: str) -> Callable[[Config, TaskPreset], Config]:
    """rl-zoo's hyperparameters of `algorithm` on the task (`bps.methods.zoo`); observations
    are not normalized (the zoo's setting on these tasks)."""
    def adapt(config: Config, preset: TaskPreset) -> Config:
        from bps.methods.zoo import zoo_config

        env = dataclasses.replace(config.env, normalize_observations=False)
        return config.replace(env=env, deeprl=zoo_config(algorithm, preset.env_id))

    return adapt


def _sac() -> type[Method]:
    from bps.methods.deeprl import SAC

    return SAC


def _td3() -> type[Method]:
    from bps.methods.deeprl import TD3

    return TD3
def _cmaes() -> type[Method]:
    from bps.methods.cma_es import CMAES

    return CMAES


DEFAULT_ABS: dict[str, Any] = {"aggregation": "stacked", "weight_gate": "held-out"}
"""`abs`'s two departures from the paper's ABS (results/decisions/2026-12-25-default-abs.md):
the critics' weights fitted by non-negative least squares on the window, kept only while they
predict the window held out (else the flat mean)."""

PAPER_TD_BUDGET: dict[str, Any] = {"hidden": 256, "batch_size": 256, "td_steps_first": 1000,
                                   "td_steps_center": 10_000, "td_steps_query": 5000,
                                   "max_states": 0}
"""The paper's critic budget and width, with every visited state in the mean."""

PAPER_ABS = "abs-paper"
"""The paper's ABS with BPS's CPU budget, the method the Fig. 4 arms ablate."""


def _abs_method(name: str, summary: str, changes: dict[str, Any] | None = None,
                ablation_of: str | None = None) -> MethodSpec:
    return MethodSpec(name=name, summary=summary, factory=_abs, adapt=_abs_adapt(changes or {}),
                      requires=LOCAL_BO_WITH_CRITICS, ablation_of=ablation_of)


_SPECS = [
    _abs_method("abs", "ABS, BPS's default: the paper's ABS with a critic budget sized for a CPU "
                "(64 wide; 200/200/20 TD steps) and the critics weighted by non-negative least "
                "squares on the window while their held-out R² there is above 0, else averaged",
                DEFAULT_ABS),
    _abs_method(PAPER_ABS, "ABS as the paper weights its critics (softmax of R², reset of the "
                "worst), with the CPU critic budget"),
    _abs_method("abs-paper-budget", "abs-paper with the paper's critic budget (256 wide; "
                "1k/10k/5k TD steps; every visited state in the mean)", PAPER_TD_BUDGET),
    _abs_method("abs-released", "abs-paper as the released code behaves (ALGORITHM §10: B1, "
                "B2, B4)", {"mode": "released"}),
    # the arms of the paper's Fig. 4 ablate its ABS: softmax weights and reset
    _abs_method("abs-single", "Fig. 4 ablation of abs-paper: a single critic",
                {"critics": 1, "aggregation": "single", "reset_worst": False}, PAPER_ABS),
    _abs_method("abs-average", "Fig. 4 ablation of abs-paper: uniform average of 5 critics, "
                "no reset", {"aggregation": "mean", "reset_worst": False}, PAPER_ABS),
    _abs_method("abs-softmax", "Fig. 4 ablation of abs-paper: softmax of R², no reset",
                {"reset_worst": False}, PAPER_ABS),
    _abs_method("abs-average-reset", "Fig. 4 ablation of abs-paper: uniform average with reset",
                {"aggregation": "mean"}, PAPER_ABS),
    MethodSpec(name="mpd", summary="MPD: most-probable-descent local BO (constant mean, 0.01 walk)",
               factory=_mpd, requires=LOCAL_BO),
    MethodSpec(name="gibo", summary="GIBO: gradient-information local BO (normalized step)",
               factory=_gibo, requires=LOCAL_BO),
    MethodSpec(name="ars", summary="ARS with the ABS paper's settings (discounted scaled objective)",
               factory=_ars),
    MethodSpec(name="ars-original",
               summary="ARS with the original ARS paper's settings (undiscounted return minus "
                       "survival bonus, clipped linear action)",
               factory=_ars, adapt=_ars_original),
    MethodSpec(name="cma-es",
               summary="CMA-ES (pycma) on the policy's θ: a baseline black-box optimizer "
                       "(σ₀ = the task's ARS noise, pycma's population, one episode each)",
               factory=_cmaes, adapt=_cma_es),
    MethodSpec(name="sac", summary="SAC from Stable-Baselines3 (extra: deeprl), rl-zoo's tuned "
               "hyperparameters; its deterministic actor measured every --deeprl.iteration-"
               "episodes learning episodes", factory=_sac, adapt=_deeprl_adapt("sac"),
               requires=DEEP_RL, reference=True),
    MethodSpec(name="td3", summary="TD3 from Stable-Baselines3 (extra: deeprl), rl-zoo's tuned "
               "hyperparameters; its actor measured every --deeprl.iteration-episodes learning "
               "episodes", factory=_td3, adapt=_deeprl_adapt("td3"), requires=DEEP_RL,
               reference=True),
]

METHODS: dict[str, MethodSpec] = {spec.name: spec for spec in _SPECS}


def get_method(name: str) -> MethodSpec:
    if name not in METHODS:
        raise ConfigError(f"Unknown method {name!r}. Expected one of: {', '.join(METHODS)} "
                          "(run `bps list`).")
    return METHODS[name]
