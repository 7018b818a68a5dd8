"""The paper's configuration of a registered method on a task: the task's preset, then the
method's adaptation of it, then the caller's overrides.

Above both layers it joins: `bps.presets` knows tasks and no method, the registry knows methods
and reads a preset only through the `adapt` it is handed here.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from bps.config import Config
from bps.methods.registry import get_method
from bps.presets import resolve_task


def make_config(method: str, task: str, **run_fields: Any) -> Config:
    """The paper's configuration of `method` on `task`; `run_fields` override RunConfig."""
    spec = get_method(method)
    preset, v4, _ = resolve_task(task)
    config = spec.adapt(preset.config(method, task, v4), preset)
    return config.replace(run=dataclasses.replace(config.run, **run_fields))


def config_from_options(method: str, task: str, options: list[str]) -> Config:
    """The paper's configuration of `method` on `task`, overridden by `bps run`-style options
    (e.g. ["--episodes", "200", "--bo.gp-restarts", "8"])."""
    import tyro

    return tyro.cli(Config, default=make_config(method, task), args=options,
                    prog=f"bps run {method} {task}")
