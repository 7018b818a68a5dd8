"""Protocols: how much a run spends on its GP fits and on the measurement of its candidates.

BPS's protocol (the default) fits the GP warm-started from the last fit, prunes acquisition
starts, and screens the queries before re-evaluating them. The paper's protocol fits from 32
random starts after every datum, runs every acquisition start to its end and re-evaluates every
candidate. `--protocol paper` applies it to any method, before the run's other options.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Literal

from bps.config import Config
from bps.errors import ConfigError

Protocol = Literal["bps", "paper"]

PROTOCOLS: dict[str, dict[str, dict[str, Any]]] = {
    "bps": {},
    "paper": {"bo": {"gp_restarts": 32, "gp_warm_start": False, "gp_query_fit": "multistart",
                     "acquisition_prune_rounds": 0},
              "run": {"eval_candidates": "all"}},
}
"""The fields each protocol sets, by Config section."""


def apply_protocol(config: Config, protocol: str) -> Config:
    if protocol not in PROTOCOLS:
        raise ConfigError(f"Unknown protocol {protocol!r}: expected one of {', '.join(PROTOCOLS)}"
                          " (--protocol paper is the paper's GP fits and re-evaluation).")
    return config.replace(**{section: dataclasses.replace(getattr(config, section), **changes)
                             for section, changes in PROTOCOLS[protocol].items()})


def split_protocol(options: list[str]) -> tuple[str, list[str]]:
    """(`--protocol` value, the other options) of a `bps run`-style option list."""
    rest, protocol, i = [], "bps", 0
    while i < len(options):
        option = options[i]
        if option == "--protocol":
            if i + 1 >= len(options):
                raise ConfigError("--protocol needs a value: bps or paper.")
            protocol, i = options[i + 1], i + 2
            continue
        if option.startswith("--protocol="):
            protocol = option.split("=", 1)[1]
        elif option == "--":
            rest.extend(options[i:])
            break
        else:
            rest.append(option)
        i += 1
    if protocol not in PROTOCOLS:
        raise ConfigError(f"--protocol {protocol}: expected one of {', '.join(PROTOCOLS)}.")
    return protocol, rest
