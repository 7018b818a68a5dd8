"""The configuration of a registered method (or a variant file) on a task: the task's preset,
then the method's adaptation of it, then the protocol, then the variant's changes, then the
caller's overrides.

Above both layers it joins: `bps.presets` knows tasks and no method, the registry knows methods
and reads a preset only through the `adapt` it is handed here.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from bps.config import Config
from bps.methods.registry import get_method
from bps.presets import TASKS, resolve_task
from bps.protocol import apply_protocol, split_protocol
from bps.variants import is_variant_file, load_variant


def make_config(method: str, task: str, protocol: str = "bps", **run_fields: Any) -> Config:
    """The configuration of `method` (a registered name or a variant's .toml file) on `task`
    under `protocol`; `run_fields` override RunConfig."""
    variant = load_variant(method) if is_variant_file(method) else None
    name = variant.method if variant else method
    spec = get_method(name)
    preset, v4, custom = resolve_task(task)
    config = spec.adapt(preset.config(name, task, v4), preset)
    if variant:
        config = apply_protocol(config, variant.protocol)
    config = apply_protocol(config, protocol)
    if variant:
        preset_name = None if custom else next(k for k, p in TASKS.items() if p is preset)
        config = variant.apply(config, preset_name)
    return config.replace(run=dataclasses.replace(config.run, **run_fields))


def method_of(method: str) -> str:
    """The registered method that `method` (a name or a variant file) runs."""
    return load_variant(method).method if is_variant_file(method) else method


def config_from_options(method: str, task: str, options: list[str]) -> Config:
    """The configuration of `method` on `task`, overridden by `bps run`-style options
    (e.g. ["--episodes", "200", "--protocol", "paper", "--bo.gp-restarts", "8"])."""
    import tyro

    protocol, options = split_protocol(options)
    return tyro.cli(Config, default=make_config(method, task, protocol), args=options,
                    prog=f"bps run {method} {task}")
