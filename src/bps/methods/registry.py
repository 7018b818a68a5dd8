"""Registered methods: the name on the command line, the class, and its preset adaptation."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any, NamedTuple

from bps.config import Config, PolicyConfig
from bps.errors import ConfigError

if TYPE_CHECKING:
    from bps.methods.base import Method
    from bps.presets import TaskPreset


class MethodSpec(NamedTuple):
    name: str
    summary: str
    factory: Callable[[], type[Method]]
    adapt: Callable[[Config, TaskPreset], Config]

    def build(self, config: Config, spec, seed: int) -> Method:  # type: ignore[no-untyped-def]
        return self.factory()(config, spec, seed)


def _same(config: Config, preset: TaskPreset) -> Config:
    return config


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

ABS_VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "abs": ("ABS (softmax + reset) with the CPU critic budget", {}),
    "abs-mean-target": ("ABS, CPU budget, TD targets from the twin mean of fast targets "
                        "(τ 0.05 every step; see BENCHMARKS.md)",
                        {"twin_target": "mean", "tau": 0.05, "target_every": 1}),
    "abs-paper-budget": ("ABS with the paper's critic budget (256 wide; 10k/5k TD steps)",
                         PAPER_TD_BUDGET),
    "abs-released": ("ABS as the released code behaves (B1, B2, B4)", {"mode": "released"}),
    "abs-single": ("Fig. 4 ablation: a single critic", {"critics": 1, "aggregation": "single",
                                                        "reset_worst": False}),
    "abs-average": ("Fig. 4 ablation: uniform average of 5 critics, no reset",
                    {"aggregation": "mean", "reset_worst": False}),
    "abs-softmax": ("Fig. 4 ablation: softmax of R², no reset", {"reset_worst": False}),
    "abs-average-reset": ("Fig. 4 ablation: uniform average with reset", {"aggregation": "mean"}),
}


def _abs_adapt(overrides: dict[str, Any]) -> Callable[[Config, TaskPreset], Config]:
    def adapt(config: Config, preset: TaskPreset) -> Config:
        return config.replace(abs=dataclasses.replace(config.abs, step_lr=preset.abs_lr, **overrides))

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


METHODS: dict[str, MethodSpec] = {
    "mpd": MethodSpec("mpd", "MPD: most-probable-descent local BO (constant mean, 0.01 walk)",
                      _mpd, _same),
    "gibo": MethodSpec("gibo", "GIBO: gradient-information local BO (normalized step)",
                       _gibo, _same),
    "ars": MethodSpec("ars", "ARS with the ABS paper's settings (discounted scaled objective)",
                      _ars, _same),
    "ars-original": MethodSpec("ars-original", "ARS with the original ARS paper's settings "
                               "(undiscounted return minus survival bonus, clipped linear "
                               "action)", _ars, _ars_original),
}


METHODS.update({name: MethodSpec(name, summary, _abs, _abs_adapt(overrides))
                for name, (summary, overrides) in ABS_VARIANTS.items()})


def get_method(name: str) -> MethodSpec:
    if name not in METHODS:
        raise ConfigError(f"Unknown method {name!r}. Expected one of: {', '.join(METHODS)} "
                          "(run `bps list`).")
    return METHODS[name]
