"""The options of `bps run METHOD TASK`, and its help with only the sections METHOD reads.

A run's Config has a section per concern (env, policy, bo, ars, abs, run); MPD never reads the
critics' settings nor ARS the GP's. `--help` is drawn from a dataclass made for the method's
family, with the sections it does not read suppressed. Parsing accepts every section (a sweep
passes one set of options to all its methods), and warns about options that cannot matter.
"""

from __future__ import annotations

import dataclasses
import logging
import typing
from functools import cache
from typing import Any

import tyro

from bps.config import Config

log = logging.getLogger(__name__)

ALWAYS = ("env", "policy", "run")
"""Sections every method reads: the task, the policy's form and the run's budget and output."""

FRONT: tuple[tuple[str, Any, Any, str], ...] = (
    ("resume", bool, False, "Continue the interrupted run in --out from its checkpoint (same "
                            "numbers as an uninterrupted run)."),
    ("progress", bool, True, "Show a progress bar."),
)
"""Options of the command itself, before the configuration's: (name, type, default, help)."""


def sections_used(method_class: type) -> tuple[str, ...]:
    """The Config sections that instances of `method_class` read (every section when unknown)."""
    from bps.methods.abs import ABS
    from bps.methods.ars import ARS
    from bps.methods.local_bo import LocalBO

    families = ((ABS, ("bo", "abs")), (LocalBO, ("bo",)), (ARS, ("ars",)))
    for family, sections in families:
        if issubclass(method_class, family):
            return ALWAYS + sections
    return tuple(f.name for f in dataclasses.fields(Config) if f.name not in ("method", "task"))


@cache
def options_type(sections: tuple[str, ...]) -> type:
    """A frozen dataclass of `bps run`'s options with only `sections` of Config exposed."""
    hints = typing.get_type_hints(Config, include_extras=True)
    fields: list[tuple[str, Any, Any]] = [
        (name, typing.Annotated[kind, tyro.conf.arg(help=text)], dataclasses.field(default=default))
        for name, kind, default, text in FRONT]
    for f in dataclasses.fields(Config):
        hint = hints[f.name]
        if f.name not in sections:
            hint = typing.Annotated[hint, tyro.conf.Suppress]
        fields.append((f.name, hint, dataclasses.field(default=f.default)))
    return dataclasses.make_dataclass("RunOptions", fields, frozen=True)


def parse_run_options(method_class: type, default: Config, args: list[str],
                      prog: str) -> tuple[Config, dict[str, Any]]:
    """Parse `args` over `default`; returns the Config and the command's own options."""
    used = sections_used(method_class)
    asks_help = any(a in ("-h", "--help") for a in args)
    every = tuple(f.name for f in dataclasses.fields(Config))
    kind = options_type(used if asks_help else every)
    front = {name: value for name, _, value, _ in FRONT}
    start = kind(**front, **{f.name: getattr(default, f.name) for f in dataclasses.fields(Config)})
    parsed = tyro.cli(kind, default=start, args=args, prog=prog)
    config = Config(**{f.name: getattr(parsed, f.name) for f in dataclasses.fields(Config)})
    for name in every:
        if name not in used and name not in ("method", "task") and \
                getattr(config, name) != getattr(default, name):
            log.warning("%s does not read the %s section: its --%s.* options have no effect",
                        default.method, name, name)
    return config, {name: getattr(parsed, name) for name in front}
