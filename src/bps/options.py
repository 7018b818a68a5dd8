"""The options of `bps run METHOD TASK`, and its help with only the sections METHOD reads.

A run's Config has a section per concern (env, policy, bo, ars, abs, cma, deeprl, run); MPD
never reads the critics' settings nor ARS the GP's. `--help` is drawn from a dataclass made for
the method's family, with the sections it does not read suppressed. Parsing accepts every section (a sweep
passes one set of options to all its methods), and warns about options that cannot matter.
"""

from __future__ import annotations

import dataclasses
import logging
import typing
from functools import cache
from typing import Any, Literal

import tyro

from bps.config import Config

log = logging.getLogger(__name__)

ALWAYS = ("env", "policy", "run")
"""Sections every method reads: the task, the policy's form and the run's budget and output."""

FRONT: tuple[tuple[str, Any, Any, str], ...] = (
    ("resume", bool, False, "Continue the interrupted run in --out from its checkpoint (same "
                            "numbers as an uninterrupted run; `bps resume RUN_DIR` does the same "
                            "without retyping the options)."),
    ("progress", bool, True, "Show a progress bar."),
    ("protocol", Literal["bps", "paper"], "bps",
     "bps: BPS's cheaper GP fits and screened re-evaluation; paper: the paper's (32-start GP fits "
     "after every datum, every candidate re-evaluated). Applied before the other options."),
)
"""Options of the command itself, before the configuration's: (name, type, default, help)."""


MPD_WALK = ("mpd_step", "mpd_probability", "mpd_max_steps")
"""BOConfig fields that only MPD's walk reads."""


def sections_used(method_class: type) -> tuple[str, ...]:
    """The Config sections that instances of `method_class` read (every section when unknown)."""
    return tuple(_family(method_class)[0])


def _family(method_class: type) -> tuple[tuple[str, ...], dict[str, tuple[str, ...]]]:
    """(sections read, fields of those sections not read) of a method class's family."""
    from bps.methods.abs import ABS
    from bps.methods.ars import ARS
    from bps.methods.cma_es import CMAES
    from bps.methods.deeprl import SAC, TD3
    from bps.methods.gibo import GIBO
    from bps.methods.local_bo import LocalBO
    from bps.methods.mpd import MPD

    families: tuple[tuple[type, tuple[str, ...], dict[str, tuple[str, ...]]], ...] = (
        (ABS, ("bo", "abs"), {"bo": (*MPD_WALK, "gibo_lr")}),  # ABS takes its own step
        (MPD, ("bo",), {"bo": ("gibo_lr",)}), (GIBO, ("bo",), {"bo": MPD_WALK}),
        (LocalBO, ("bo",), {}), (ARS, ("ars",), {}), (CMAES, ("cma",), {}),
        (SAC, ("deeprl",), {"deeprl": TD3.uses}), (TD3, ("deeprl",), {"deeprl": SAC.uses}))
    for family, sections, unread in families:
        if issubclass(method_class, family):
            return ALWAYS + sections, unread
    return tuple(f.name for f in dataclasses.fields(Config)
                 if f.name not in ("method", "task", "variant")), {}


def _without(section: type, unread: tuple[str, ...]) -> type:
    """A subclass of the dataclass `section` whose fields `unread` are suppressed on the command
    line (a subclass, so that the other fields keep their docstrings as help)."""
    hints = typing.get_type_hints(section, include_extras=True)
    defaults = {f.name: f for f in dataclasses.fields(section)}
    fields = [(name, typing.Annotated[hints[name], tyro.conf.Suppress],
               dataclasses.field(default=defaults[name].default)) for name in unread]
    kind = dataclasses.make_dataclass(section.__name__, fields, bases=(section,), frozen=True)
    kind.__doc__ = section.__doc__  # the section's description in the help
    return kind


@cache
def options_type(sections: tuple[str, ...], unread: tuple[tuple[str, tuple[str, ...]], ...] = ()
                 ) -> type:
    """A frozen dataclass of `bps run`'s options with only `sections` of Config exposed, and in
    them not the fields `unread` names (section, fields)."""
    hints = typing.get_type_hints(Config, include_extras=True)
    hidden = dict(unread)
    fields: list[tuple[str, Any, Any]] = [
        (name, typing.Annotated[kind, tyro.conf.arg(help=text)], dataclasses.field(default=default))
        for name, kind, default, text in FRONT]
    for f in dataclasses.fields(Config):
        hint = hints[f.name]
        if f.name not in sections:
            hint = typing.Annotated[hint, tyro.conf.Suppress]
        elif f.name in hidden:
            hint = _without(typing.get_type_hints(Config)[f.name], hidden[f.name])
        fields.append((f.name, hint, dataclasses.field(default=f.default)))
    return dataclasses.make_dataclass("RunOptions", fields, frozen=True)


def parse_run_options(method_class: type, default: Config, args: list[str],
                      prog: str) -> tuple[Config, dict[str, Any]]:
    """Parse `args` over `default`; returns the Config and the command's own options."""
    used, unread = _family(method_class)
    every = tuple(f.name for f in dataclasses.fields(Config))
    front = {name: value for name, _, value, _ in FRONT}
    if any(a in ("-h", "--help") for a in args):  # prints the help and exits
        kind = options_type(used, tuple(sorted(unread.items())))
        tyro.cli(kind, default=kind(**front, **_sections_as(kind, default)), args=args, prog=prog)
    kind = options_type(every)
    start = kind(**front, **{f.name: getattr(default, f.name) for f in dataclasses.fields(Config)})
    parsed = tyro.cli(kind, default=start, args=args, prog=prog)
    config = Config(**{f.name: getattr(parsed, f.name) for f in dataclasses.fields(Config)})
    for name in every:
        if name not in used and name not in ("method", "task", "variant") and \
                getattr(config, name) != getattr(default, name):
            log.warning("%s does not read the %s section: its --%s.* options have no effect",
                        default.method, name, name)
    return config, {name: getattr(parsed, name) for name in front}


def _sections_as(kind: type, config: Config) -> dict[str, Any]:
    """The sections of `config` as instances of `kind`'s field types (copies for help only)."""
    hints = typing.get_type_hints(kind)
    out = {}
    for f in dataclasses.fields(Config):
        value, target = getattr(config, f.name), hints[f.name]
        if isinstance(target, type) and dataclasses.is_dataclass(target) \
                and type(value) is not target:
            value = target(**{g.name: getattr(value, g.name) for g in dataclasses.fields(target)})
        out[f.name] = value
    return out
