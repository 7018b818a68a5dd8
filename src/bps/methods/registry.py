"""Registered methods: the name on the command line, the class, and its preset adaptation."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, NamedTuple

from bps.config import Config
from bps.errors import ConfigError

if TYPE_CHECKING:
    from bps.methods.base import Method
    from bps.presets import TaskPreset


class MethodSpec(NamedTuple):
    name: str
    summary: str
    factory: Callable[[], type[Method]]
    adapt: Callable[[Config, TaskPreset], Config]

    def adapt_config(self, config: Config, preset: TaskPreset) -> Config:
        return self.adapt(config, preset)

    def build(self, config: Config, spec, seed: int) -> Method:  # type: ignore[no-untyped-def]
        return self.factory()(config, spec, seed)


def _same(config: Config, preset: TaskPreset) -> Config:
    return config


def _ars_original(config: Config, preset: TaskPreset) -> Config:
    """The original ARS paper: undiscounted return minus the survival bonus, its step sizes."""
    env = dataclasses.replace(config.env, gamma=1.0, reward_scale=1.0,
                              survival_bonus=preset.survival_bonus)
    return config.replace(env=env, ars=preset.ars_original or preset.ars)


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
                               "(undiscounted return minus survival bonus)", _ars, _ars_original),
}


def get_method(name: str) -> MethodSpec:
    if name not in METHODS:
        raise ConfigError(f"Unknown method {name!r}. Expected one of: {', '.join(METHODS)} "
                          "(run `bps list`).")
    return METHODS[name]
