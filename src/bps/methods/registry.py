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
    uses_critics: bool = False
    """Trains a critic ensemble and logs its R² (the report's Fig. 2 panels)."""
    ablation_of: str | None = None
    """The method of which this is an ablation arm (the report's Fig. 4 plots the arms beside
    it); None for a method in its own right."""

    def build(self, config: Config, spec: EnvSpec, seed: int) -> Method:
        return self.factory()(config, spec, seed)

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


def _ars_original(config: Config, preset: TaskPreset) -> Config:
    """The original ARS paper: undiscounted return minus the survival bonus, its step sizes, and
    its raw linear action clipped to the box (not tanh)."""
    env = dataclasses.replace(config.env, gamma=1.0, reward_scale=1.0,
                              survival_bonus=preset.survival_bonus)
    return config.replace(env=env, ars=preset.ars_original or preset.ars,
                          policy=PolicyConfig(squash="clip"))


PAPER_TD_BUDGET: dict[str, Any] = {"hidden": 256, "batch_size": 256, "td_steps_first": 1000,
                                   "td_steps_center": 10_000, "td_steps_query": 5000,
                                   "max_states": 0}
"""The paper's critic budget and width, with every visited state in the mean."""


PAPER_PROTOCOL: dict[str, dict[str, Any]] = {
    "bo": {"gp_restarts": 32, "gp_warm_start": False, "gp_query_fit": "multistart",
           "acquisition_prune_rounds": 0},
    "run": {"eval_candidates": "all"},
}
"""The paper's local-BO protocol where BPS's defaults are cheaper (BENCHMARKS.md, issue 15): 32
random starts for every GP fit after every datum, every acquisition start run to its end, and
every candidate re-evaluated for the best-so-far curve."""


ABS_PAPER_PROTOCOL: dict[str, Any] = {"validation_states": 0, "query_training": "each-query"}
"""ABS's part of the protocol: the critics are trained after every datum and scored on every
kept state of each policy."""


def paper_protocol(config: Config) -> Config:
    return config.replace(**{section: dataclasses.replace(getattr(config, section), **changes)
                             for section, changes in PAPER_PROTOCOL.items()})


def _paper(config: Config, preset: TaskPreset) -> Config:
    return paper_protocol(config)


def _abs_adapt(overrides: dict[str, Any], protocol: bool = False, per_task: bool = False,
               bo: dict[str, Any] | None = None,
               env_overrides: dict[str, dict[str, Any]] | None = None,
               ) -> Callable[[Config, TaskPreset], Config]:
    def adapt(config: Config, preset: TaskPreset) -> Config:
        config = paper_protocol(config) if protocol else config
        if bo:
            config = config.replace(bo=dataclasses.replace(config.bo, **bo))
        # every query is re-evaluated: ABS's test R² (the paper's Fig. 2) is computed on them all,
        # and in the background it costs ABS next to nothing (its critics take longer)
        run = dataclasses.replace(config.run, eval_candidates="all")
        changes = {**(ABS_PAPER_PROTOCOL if protocol else {}), **overrides,
                   **(dict(preset.abs_critics) if per_task else {}),
                   **(env_overrides or {}).get(preset.env_id, {})}
        return config.replace(abs=dataclasses.replace(config.abs, step_lr=preset.abs_lr, **changes),
                              run=run)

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


CRITIC_V2: dict[str, Any] = {"twin_target": "mean", "tau": 0.05, "target_every": 1,
                             "critic_lr": 1e-3, "validation_states": 64}
"""abs-critic-v2's critic options, chosen on checkpoints (BENCHMARKS.md, critic quality)."""

STACKED: dict[str, Any] = {"aggregation": "stacked"}
"""The critics' weights fitted by non-negative least squares on the window (sessions 10–19's `abs`)."""
GATED: dict[str, Any] = {**STACKED, "weight_gate": "held-out"}
"""`abs` of sessions 20–27 (`abs-gated`): the stacked weights only while they predict the window
held out (the best Swimmer learning measured, and above MPD's mean on Hopper too; BENCHMARKS.md,
session 20)."""

CRITIC_V3: dict[str, Any] = {**STACKED, **CRITIC_V2, "window_normalizer": "measured"}
CRITIC_V4: dict[str, Any] = {**CRITIC_V3, "mean_offset": "fitted"}
CRITIC_V5: dict[str, Any] = {**CRITIC_V4, "reset_count": 2, "weight_gate": "held-out"}
"""The options of abs-critic-v3, -v4 and -v5, each the one before plus what its name adds."""

CRITIC_V6: dict[str, Any] = {**CRITIC_V4, "weight_gate": "held-out"}
"""abs-critic-v6's shared options: abs-critic-v4's critics, gated as `abs-gated` (abs-critic-v5
without its second reset); a task preset's `abs_critics` go over them (Swimmer's TD budget)."""

CRITIC_V7: dict[str, Any] = {**CRITIC_V6, "step_cap": 0.5}
"""abs-critic-v7: abs-critic-v6 whose steps stop at half the upper lengthscale bound (session 23:
v6 capped up to 71 % of its Hopper steps, capped steps lose against their half, and Hopper seed 0
stood still at its design's best point, as abs-critic-v4's and -v5's had)."""

TAKE_BACK: dict[str, Any] = {"take_back": 2.0}
"""abs-critic-v8's BOConfig change: a center that fell more than 2 standard errors below the last
kept one is given up, at most once in a row (session 25: v6's stalled Hopper seeds fell after
capped steps and never came back)."""

TAKE_BACK_RECHECK: dict[str, Any] = {**TAKE_BACK, "take_back_recheck": True, "take_back_limit": 3}
"""abs-critic-v9's BOConfig change: abs-critic-v8's take-back, judged against the kept center
played again (E learning episodes) rather than its old measurement, up to 3 in a row (session 26:
v8's limit of 1 kept centers that fell from 0.42 to 0.05 right after a take-back; with a fresh
bar the limit only bounds how far ABS's cap halves, to b/8)."""

CRITIC_V10: dict[str, Any] = {**CRITIC_V6, "gated_offset": "none"}
"""abs-critic-v10's critic options: v6's, whose closed weight gate falls back to the flat mean
through Ĵ(θ) instead of through the window's mean score (session 27: on the demo task, seed 0,
v8 reached 139.6 where abs-gated reached 530.2, and v6 without the offset 524.6)."""

CRITIC_V11_ENVS: dict[str, dict[str, Any]] = {"InvertedPendulum-v5": {"gated_offset": "none"}}
"""abs-critic-v11's one change to abs-critic-v8, by Gymnasium id (the `inverted-pendulum` presets,
or that id given as a task; another version of it is another task): on InvertedPendulum a closed
weight gate falls back to the flat mean through Ĵ(θ), as abs-critic-v10's does (session 27, five
seeds at 400 episodes: v8 0.805 ± 0.091, v10 0.976 ± 0.014, abs-gated 0.974 ± 0.019; chosen on
those same seeds, so in-sample). On every other task v11 is v8 field by field."""

WINDOW_REPLAY: dict[str, Any] = {"minibatch_indices": "torch", "recent_fraction": 1.0,
                                 "recent_rows": "window"}
"""Every TD minibatch from the window's own episodes (session 22: Hopper's acceptance run at 0.55)."""

PAPER_ABS = "abs-softmax-reset"
"""The paper's ABS with BPS's CPU budget, the method the Fig. 4 arms ablate."""


def _abs_variant(name: str, summary: str, overrides: dict[str, Any] | None = None,
                 ablation_of: str | None = None, paper_protocol: bool = False,
                 per_task: bool = False, bo: dict[str, Any] | None = None,
                 env_overrides: dict[str, dict[str, Any]] | None = None) -> MethodSpec:
    """An ABS configuration: `overrides` of ABSConfig on every task, then, with `per_task`, the
    task preset's own `abs_critics` over them, then `env_overrides[env_id]` for the task of that
    Gymnasium id; `bo`: BOConfig fields it sets."""
    return MethodSpec(name=name, summary=summary, factory=_abs,
                      adapt=_abs_adapt(overrides or {}, paper_protocol, per_task, bo,
                                       env_overrides),
                      requires=LOCAL_BO_WITH_CRITICS, uses_critics=True, ablation_of=ablation_of)


_SPECS = [
    MethodSpec(name="mpd", summary="MPD: most-probable-descent local BO (constant mean, 0.01 walk)",
               factory=_mpd, requires=LOCAL_BO),
    MethodSpec(name="mpd-paper", summary="MPD with the paper's GP protocol (32-start fits after "
               "every datum, every candidate re-evaluated)", factory=_mpd, adapt=_paper,
               requires=LOCAL_BO),
    MethodSpec(name="gibo", summary="GIBO: gradient-information local BO (normalized step)",
               factory=_gibo, requires=LOCAL_BO),
    MethodSpec(name="gibo-paper", summary="GIBO with the paper's GP protocol", factory=_gibo,
               adapt=_paper, requires=LOCAL_BO),
    MethodSpec(name="ars", summary="ARS with the ABS paper's settings (discounted scaled objective)",
               factory=_ars),
    MethodSpec(name="ars-original",
               summary="ARS with the original ARS paper's settings (undiscounted return minus "
                       "survival bonus, clipped linear action)",
               factory=_ars, adapt=_ars_original),
    _abs_variant("abs", "ABS with the CPU critic budget and abs-critic-v11's options (not the "
                 "paper): critics trained on twin-mean targets (τ 0.05 every step; on Swimmer 9× "
                 "the TD samples with the paper's twin-min targets), weighted by non-negative "
                 "least squares on the window only while their held-out R² there is above 0, "
                 "with a fitted offset in the prior mean (on InvertedPendulum-v5 only while the "
                 "gate is open), and a take-back of a new center that fell more than 2 standard "
                 "errors below the last kept one (the default since session 28; BENCHMARKS.md)",
                 CRITIC_V6, per_task=True, bo=TAKE_BACK,
                 env_overrides=CRITIC_V11_ENVS),
    _abs_variant("abs-gated", "`abs` of sessions 20–27: stacked weights gated by their held-out "
                 "R², the CPU budget's critics, no offset, no take-back; kept so that their "
                 "results stay reproducible", GATED),
    _abs_variant("abs-stacked", "`abs` of sessions 10–19: stacked weights, never gated, kept so "
                 "that their results stay reproducible", STACKED),
    _abs_variant(PAPER_ABS, "ABS with the paper's critic weights (softmax of R²) and "
                 "reset: the `abs` of sessions 7–9, kept so that their results stay reproducible"),
    _abs_variant("abs-mean-target", "ABS, CPU budget, TD targets from the twin mean of fast targets "
                 "(τ 0.05 every step; see BENCHMARKS.md)",
                 {"twin_target": "mean", "tau": 0.05, "target_every": 1}),
    _abs_variant("abs-paper", "ABS, CPU critic budget trained after every datum, the paper's GP "
                 "protocol", {}, paper_protocol=True),
    _abs_variant("abs-cpu-v1", "`abs` of sessions 1–6, before the cheaper GP protocol (same "
                 "numbers as abs-paper), kept so that old results stay reproducible", {},
                 paper_protocol=True),
    _abs_variant("abs-paper-budget", "ABS with the paper's critic budget (256 wide; 10k/5k TD "
                 "steps) and GP protocol", PAPER_TD_BUDGET, paper_protocol=True),
    _abs_variant("abs-released", "ABS as the released code behaves (B1, B2, B4), the paper's GP "
                 "protocol", {"mode": "released"}, paper_protocol=True),
    # the arms of the paper's Fig. 4 ablate its ABS: softmax weights and reset
    _abs_variant("abs-single", "Fig. 4 ablation: a single critic",
                 {"critics": 1, "aggregation": "single", "reset_worst": False}, ablation_of=PAPER_ABS),
    _abs_variant("abs-average", "Fig. 4 ablation: uniform average of 5 critics, no reset",
                 {"aggregation": "mean", "reset_worst": False}, ablation_of=PAPER_ABS),
    _abs_variant("abs-softmax", "Fig. 4 ablation: softmax of R², no reset",
                 {"reset_worst": False}, ablation_of=PAPER_ABS),
    _abs_variant("abs-average-reset", "Fig. 4 ablation: uniform average with reset",
                 {"aggregation": "mean"}, ablation_of=PAPER_ABS),
    _abs_variant("abs-critic-v2", "ABS, CPU budget, twin-mean targets (τ 0.05 every step), Adam "
                 "1e-3, R² on 64 states per policy (BENCHMARKS.md, critic quality)",
                 CRITIC_V2),
    _abs_variant("abs-critic-v3", "abs-stacked with abs-critic-v2's critics and R² of "
                 "each window policy under the normalizer it was played under: the best Hopper "
                 "R² measured at the CPU budget, below 0.5 (BENCHMARKS.md, session 15)",
                 CRITIC_V3),
    _abs_variant("abs-critic-v4", "abs-critic-v3 with a fitted offset b in the prior mean "
                 "(m_θ(θ) = Ĵ(θ) + b, least squares with the stacked weights; not the paper): "
                 "Hopper R² above 0.5 at 600 episodes, learning no better than abs-stacked "
                 "(BENCHMARKS.md, session 16)",
                 CRITIC_V4),
    _abs_variant("abs-critic-v5", "abs-critic-v4 that resets up to 2 critics with R² < 0 at each "
                 "center and keeps the critics' weights only while their held-out R² on the window "
                 "is above 0, else the flat mean with its offset (a candidate default; not the "
                 "paper; BENCHMARKS.md, session 19)",
                 CRITIC_V5),
    _abs_variant("abs-critic-v6", "`abs-gated` with abs-critic-v4's critics (twin-mean targets, τ 0.05 "
                 "every step, Adam 1e-3, R² on 64 states under each policy's own normalizer, a "
                 "fitted offset) and, per task, the TD budget its window R² needs (Swimmer: "
                 "2,000 TD steps of 128 per iteration with abs-gated's targets; not the paper): window "
                 "R² above 0.5 on Hopper's 3 seeds and on Swimmer's seeds 0 and 1 (not 2) at 600 / "
                 "400 episodes, the candidate default (BENCHMARKS.md, session 23)", CRITIC_V6, per_task=True),
    _abs_variant("abs-critic-v7", "abs-critic-v6 whose steps stop at half the upper lengthscale "
                 "bound (--abs.step-cap 0.5; not the paper): v6 capped up to 71 % of its Hopper steps "
                 "and stalled on seed 0, which this released; seeds 1 and 2 then stalled "
                 "instead (a study preset; BENCHMARKS.md, session 23)", CRITIC_V7,
                 per_task=True),
    _abs_variant("abs-critic-v8", "abs-critic-v6 that gives up a new center whose measured "
                 "objective fell more than 2 standard errors below the last kept one, at most "
                 "once in a row (--bo.take-back 2; not the paper): at 2,000 Hopper episodes above "
                 "v6's 5,000-episode values on v6's three stalled seeds (0.835 against 0.520), "
                 "but seed 1 stood at 0.43; Swimmer unchanged on 2 seeds (a study preset; "
                 "BENCHMARKS.md, session 25)", CRITIC_V6, per_task=True, bo=TAKE_BACK),
    _abs_variant("abs-critic-v9", "abs-critic-v8 whose fallen centers are judged against the "
                 "kept center played again (E learning episodes, --bo.take-back-recheck), up to 3 "
                 "in a row (--bo.take-back-limit 3; not the paper): v8 kept centers that fell "
                 "right after a take-back, as Hopper seed 1's from 0.42 to 0.05 (a study preset, "
                 "not yet measured; BENCHMARKS.md, session 26)", CRITIC_V6, per_task=True,
                 bo=TAKE_BACK_RECHECK),
    _abs_variant("abs-critic-v10", "abs-critic-v8 whose closed weight gate uses the flat mean "
                 "through Ĵ(θ), the offset only while the critics keep their weights "
                 "(--abs.gated-offset none; not the paper): on InvertedPendulum's demo seed v8 "
                 "reached 139.6 where abs-gated reached 530.2 (a study preset, not yet measured "
                 "at length; BENCHMARKS.md, session 27)", CRITIC_V10, per_task=True, bo=TAKE_BACK),
    _abs_variant("abs-critic-v11", "abs-critic-v8 on every task but InvertedPendulum, where "
                 "it is abs-critic-v10 (--abs.gated-offset none; not the paper): there v8 fell "
                 "below abs-gated on 4 of 5 seeds (0.805 against 0.974) and v10 did not (0.976, "
                 "chosen on those seeds); `abs` since session 28 (BENCHMARKS.md)", CRITIC_V6,
                 per_task=True, bo=TAKE_BACK, env_overrides=CRITIC_V11_ENVS),
    _abs_variant("abs-window", "`abs-gated` whose critics train on the window's own episodes only "
                 "(every TD minibatch; not the paper, which samples the whole buffer): Hopper's "
                 "window R² above 0.5 at 600 episodes and 7× its simulation, Swimmer's not "
                 "(BENCHMARKS.md, session 22)", {**GATED, **WINDOW_REPLAY}),
    _abs_variant("abs-fast", "ABS with the critics fixed between an iteration's queries (their "
                 "TD steps after the last one) and R² on 64 states: 7–9× its simulation on "
                 "Hopper, but below abs-paper on 3 of 3 guard seeds (BENCHMARKS.md)",
                 {"query_training": "last-query", "validation_states": 64}),
]

METHODS: dict[str, MethodSpec] = {spec.name: spec for spec in _SPECS}


def get_method(name: str) -> MethodSpec:
    if name not in METHODS:
        raise ConfigError(f"Unknown method {name!r}. Expected one of: {', '.join(METHODS)} "
                          "(run `bps list`).")
    return METHODS[name]
