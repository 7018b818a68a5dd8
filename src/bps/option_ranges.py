"""The admissible value of every option, checked generically over the configuration's sections.

`Config.validate` calls `check_fields` first: each field must have its annotated type (a bool is
not an int, a float is finite) and its number must lie in its `RANGES` entry. Cross-field rules
(a window that holds an iteration, top_b ≤ directions) stay in `Config.validate`.
"""

from __future__ import annotations

import dataclasses
import math
import os
import typing
from pathlib import Path
from typing import Any, Literal, NamedTuple


class Range(NamedTuple):
    """An interval of admissible numbers; None is unbounded on that side."""

    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False

    def admits(self, x: float) -> bool:
        if self.low is not None and (x <= self.low if self.low_open else x < self.low):
            return False
        return self.high is None or (x < self.high if self.high_open else x <= self.high)

    def __str__(self) -> str:
        if self.high is None:
            return "any finite number" if self.low is None else \
                f"{'>' if self.low_open else '≥'} {self.low:g}"
        if self.low is None:
            return f"{'<' if self.high_open else '≤'} {self.high:g}"
        left, right = "(" if self.low_open else "[", ")" if self.high_open else "]"
        return f"in {left}{self.low:g}, {self.high:g}{right}"


POSITIVE = Range(0, low_open=True)
NON_NEGATIVE = Range(0)
AT_LEAST_ONE = Range(1)
ANY = Range()
UNIT_OPEN_LEFT = Range(0, 1, low_open=True)
INT_BOUND = 2**63
"""Whole numbers are 64-bit (NumPy's seeds and counters): none reaches this in size."""

RANGES: dict[str, Range] = {
    "env.max_episode_steps": AT_LEAST_ONE,
    "env.gamma": UNIT_OPEN_LEFT,
    "env.reward_scale": POSITIVE,
    "env.survival_bonus": ANY,
    "env.action_noise": NON_NEGATIVE,
    "env.observation_noise": NON_NEGATIVE,
    "env.reset_noise_scale": NON_NEGATIVE,
    "policy.hidden": NON_NEGATIVE,  # 0: the linear policy
    "bo.sigma": POSITIVE,
    "bo.queries": AT_LEAST_ONE,
    "bo.window": Range(2),
    "bo.center_rollouts": AT_LEAST_ONE,
    "bo.lengthscale_bounds": POSITIVE,
    "bo.gp_restarts": AT_LEAST_ONE,
    "bo.acquisition_restarts": AT_LEAST_ONE,
    "bo.acquisition_prune_rounds": NON_NEGATIVE,  # 0: no pruning
    "bo.acquisition_prune_keep": AT_LEAST_ONE,
    "bo.acquisition_box": POSITIVE,
    "bo.mpd_step": POSITIVE,
    "bo.mpd_probability": Range(0.5, 1, high_open=True),  # below 1/2 the walk descends
    "bo.mpd_max_steps": AT_LEAST_ONE,
    "bo.gibo_lr": POSITIVE,
    "bo.noise_floor": POSITIVE,
    "bo.take_back": NON_NEGATIVE,  # 0: off
    "bo.take_back_limit": AT_LEAST_ONE,
    "ars.step_size": POSITIVE,
    "ars.noise": POSITIVE,
    "ars.directions": AT_LEAST_ONE,
    "ars.top_b": AT_LEAST_ONE,
    "cma.sigma0": POSITIVE,
    "cma.popsize": NON_NEGATIVE,  # 0: pycma's default; 1 is refused in Config.validate
    "abs.critics": AT_LEAST_ONE,
    "abs.hidden": AT_LEAST_ONE,
    "abs.dropout": Range(0, 1, high_open=True),
    "abs.critic_lr": POSITIVE,
    "abs.batch_size": AT_LEAST_ONE,
    "abs.tau": UNIT_OPEN_LEFT,
    "abs.target_every": AT_LEAST_ONE,
    "abs.td_steps_first": NON_NEGATIVE,
    "abs.td_steps_center": NON_NEGATIVE,
    "abs.td_steps_query": NON_NEGATIVE,
    "abs.max_states": NON_NEGATIVE,  # 0: all states
    "abs.replay_capacity": AT_LEAST_ONE,
    "abs.step_lr": POSITIVE,
    "abs.step_cap": POSITIVE,
    "abs.threads": NON_NEGATIVE,  # 0: torch's default
    "abs.recent_fraction": Range(0, 1),
    "abs.recent_transitions": AT_LEAST_ONE,
    "abs.center_return_fraction": Range(0, 1),
    "abs.reset_count": AT_LEAST_ONE,  # none: --abs.no-reset-worst
    "abs.validation_states": NON_NEGATIVE,  # 0: all kept states
    "abs.gate_r2": Range(high=1),  # an R²: never above 1
    "deeprl.iteration_episodes": AT_LEAST_ONE,
    "deeprl.learning_rate": POSITIVE,
    "deeprl.buffer_size": AT_LEAST_ONE,
    "deeprl.learning_starts": NON_NEGATIVE,
    "deeprl.batch_size": AT_LEAST_ONE,
    "deeprl.tau": UNIT_OPEN_LEFT,
    "deeprl.gamma": Range(0, 1),
    "deeprl.gradient_steps": AT_LEAST_ONE,
    "deeprl.net_arch": AT_LEAST_ONE,
    "deeprl.action_noise": NON_NEGATIVE,  # 0: no exploration noise
    "deeprl.policy_delay": AT_LEAST_ONE,
    "deeprl.target_policy_noise": NON_NEGATIVE,
    "deeprl.target_noise_clip": NON_NEGATIVE,
    "deeprl.threads": NON_NEGATIVE,  # 0: torch's default
    "run.seed": NON_NEGATIVE,  # NumPy's SeedSequence takes non-negative entropy only
    "run.episodes": AT_LEAST_ONE,
    "run.workers": NON_NEGATIVE,  # 0: one per core
    "run.eval_episodes": AT_LEAST_ONE,
    "run.eval_z": NON_NEGATIVE,
    "run.checkpoint_every": AT_LEAST_ONE,
    "run.episode_timeout": Range(0, 1e6),  # 0: no limit; at most 11.6 days
    "run.target_return": ANY,
}
"""Keyed by `section.field`; tests/test_option_ranges.py checks every numeric field has one."""

UNFLAGGED_SECTIONS = ("run",)
"""Sections whose CLI flags carry no prefix (`--episodes`, not `--run.episodes`)."""


def flag(section: str, name: str) -> str:
    dashed = name.replace("_", "-")
    return f"--{dashed}" if section in UNFLAGGED_SECTIONS else f"--{section}.{dashed}"


def _number_problem(value: Any, hint: Any) -> str | None:
    """Why `value` is not a number of type `hint` (int or float), or None."""
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"a number ({hint.__name__})"
    if hint is int and not isinstance(value, int):
        return "a whole number"
    if hint is int and not -INT_BOUND < value < INT_BOUND:
        return f"a whole number of at most {INT_BOUND - 1} in size"
    if not math.isfinite(value):
        return "a finite number"
    return None


def _field_problem(key: str, value: Any, hint: Any, choices: bool = True) -> str | None:
    """What is wrong with one field's value (expected …), or None if it is admissible."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is bool:
        return None if isinstance(value, bool) else "true or false"
    if set(args) in ({int, type(None)}, {float, type(None)}):  # an optional number
        number = next(a for a in args if a is not type(None))
        return None if value is None else _field_problem(key, value, number)
    if hint in (int, float):
        wrong = _number_problem(value, hint)
        if wrong is not None:
            return wrong
        bound = RANGES.get(key, ANY)
        return None if bound.admits(value) else str(bound)
    if origin is Literal:
        if not choices and isinstance(value, str):
            return None  # another version's choice: refused when the configuration runs
        return None if value in args else "one of " + ", ".join(map(repr, args))
    if origin is tuple and len(args) == 2 and args[1] is Ellipsis:  # tuple[int, ...]
        if not isinstance(value, tuple | list) or not value:
            return "one or more numbers"
        for v in value:
            wrong = _field_problem(key, v, args[0])
            if wrong is not None:
                return f"one or more numbers, each {wrong}"
        return None
    if origin is tuple:
        if not isinstance(value, tuple | list) or len(value) != len(args):
            return f"{len(args)} numbers"
        for v, h in zip(value, args, strict=True):
            wrong = _field_problem(key, v, h)
            if wrong is not None:
                return f"{len(args)} numbers, each {wrong}"
        return None
    if hint is str:
        return None if isinstance(value, str) else "text"
    if origin is dict:
        return None if isinstance(value, dict) else "a dict"
    if Path in args:  # Path | None
        return None if value is None or isinstance(value, str | os.PathLike) else "a path"
    return None


def _normalized(value: Any, hint: Any) -> Any:
    """Paths given as text become Path (the Python API accepts `out="runs/x"`)."""
    if Path in typing.get_args(hint) and isinstance(value, str | os.PathLike):
        return Path(value)
    if typing.get_origin(hint) is tuple and isinstance(value, list):
        return tuple(value)
    return value


def check_fields(config: Any, choices: bool = True) -> tuple[Any, list[str]]:
    """(config with normalized values, one problem per bad field) over every dataclass
    section of `config`. Without `choices`, a text value of a field with fixed choices passes
    (a run folder of another version may name one this version does not have)."""
    problems: list[str] = []
    sections = {}
    for section in dataclasses.fields(config):
        part = getattr(config, section.name)
        if not dataclasses.is_dataclass(part) or isinstance(part, type):
            continue
        hints = typing.get_type_hints(type(part))
        changes = {}
        for f in dataclasses.fields(part):
            value, key = getattr(part, f.name), f"{section.name}.{f.name}"
            wrong = _field_problem(key, value, hints[f.name], choices)
            if wrong is not None:
                problems.append(f"{key} ({flag(section.name, f.name)}) must be {wrong}, "
                                f"got {value!r}")
            elif _normalized(value, hints[f.name]) is not value:
                changes[f.name] = _normalized(value, hints[f.name])
        if changes:
            sections[section.name] = dataclasses.replace(part, **changes)
    return (dataclasses.replace(config, **sections) if sections else config), problems
