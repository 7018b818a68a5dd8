"""Variants as data: a TOML file that names a registered method and the options it changes.

    # benchmarks/variants/abs-take-back.toml
    method = "abs"                    # the registered method it starts from
    summary = "abs that gives up a center that fell more than 2 standard errors"
    protocol = "bps"                  # optional: "bps" (default) or "paper"

    [bo]                              # Config sections and their fields, as on the command line
    take_back = 2.0

    [tasks.swimmer.abs]               # optional: changes on one task preset (and its -v5 twin)
    batch_size = 128

`bps run FILE.toml TASK` runs it like a method; the run's config.json records every resolved
option and the variant's name, so a run folder never needs the file again.
"""

from __future__ import annotations

import dataclasses
import tomllib
import typing
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bps.config import Config
from bps.errors import ConfigError
from bps.protocol import PROTOCOLS

SECTIONS = ("env", "policy", "bo", "ars", "abs", "cma", "deeprl", "run")
TOP_KEYS = {"method", "summary", "protocol", "tasks", *SECTIONS}


def is_variant_file(method: str) -> bool:
    return method.endswith(".toml")


@dataclass(frozen=True)
class Variant:
    name: str
    """The file's stem: the label of its runs in `bps show` and `bps report`."""
    method: str
    """The registered method it changes."""
    summary: str
    protocol: str = "bps"
    changes: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Fields set on every task, by section."""
    tasks: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)
    """Fields set on one task preset, by preset name and section."""

    def apply(self, config: Config, preset_name: str | None) -> Config:
        """`config` (the base method's on the task) with the variant's changes, then those of
        the task preset `preset_name` (None: a Gymnasium id, no preset)."""
        for changes in (self.changes, self.tasks.get(preset_name or "", {})):
            config = config.replace(**{
                section: dataclasses.replace(getattr(config, section), **fields)
                for section, fields in changes.items()})
        return config.replace(variant=self.name)


def load_variant(path: str | Path) -> Variant:
    """The variant in the TOML file `path`, its keys checked against Config."""
    from bps.methods.registry import METHODS
    from bps.presets import TASKS

    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"No variant file {path}. Give a registered method (`bps list`) or "
                          "the path of a variant's .toml file.") from None
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as e:
        raise ConfigError(f"Cannot read the variant file {path}: {e}.") from None
    unknown = sorted(set(data) - TOP_KEYS)
    if unknown:
        raise ConfigError(f"{path}: unknown key(s) {', '.join(unknown)}; a variant file holds "
                          f"{', '.join(sorted(TOP_KEYS))}.")
    method = data.get("method")
    if method not in METHODS:
        raise ConfigError(f"{path}: `method` must name a registered method ({', '.join(METHODS)}),"
                          f" got {method!r}.")
    protocol = data.get("protocol", "bps")
    if protocol not in PROTOCOLS:
        raise ConfigError(f"{path}: `protocol` must be one of {', '.join(PROTOCOLS)}, got "
                          f"{protocol!r}.")
    summary = data.get("summary", "")
    if not isinstance(summary, str):
        raise ConfigError(f"{path}: `summary` must be a string.")
    tasks = data.get("tasks", {})
    if not isinstance(tasks, dict) or not all(isinstance(v, dict) for v in tasks.values()):
        raise ConfigError(f"{path}: [tasks.NAME.SECTION] tables expected under `tasks`.")
    bad = sorted(set(tasks) - set(TASKS))
    if bad:
        raise ConfigError(f"{path}: [tasks.{bad[0]}] names no task preset; expected one of "
                          f"{', '.join(TASKS)}.")
    return Variant(name=path.stem, method=method, summary=summary, protocol=protocol,
                   changes=_sections(data, f"{path}"),
                   tasks={t: _sections(v, f"{path} [tasks.{t}]") for t, v in tasks.items()})


def _sections(data: dict[str, Any], where: str) -> dict[str, dict[str, Any]]:
    out = {}
    for section in SECTIONS:
        if section not in data:
            continue
        fields = data[section]
        if not isinstance(fields, dict):
            raise ConfigError(f"{where}: [{section}] must be a table of its fields.")
        out[section] = {name: _checked(section, name, value, where)
                        for name, value in fields.items()}
    extra = sorted(set(data) - set(SECTIONS) - TOP_KEYS)
    if extra:
        raise ConfigError(f"{where}: unknown section(s) {', '.join(extra)}; expected "
                          f"{', '.join(SECTIONS)}.")
    return out


def _checked(section: str, name: str, value: Any, where: str) -> Any:
    """`value` for Config.section.name, with TOML's arrays made tuples where the field is one;
    a ConfigError if the field does not exist or the value has the wrong type."""
    cls = typing.get_type_hints(Config)[section]
    hints = typing.get_type_hints(cls)
    if name not in hints or section == "run" and name in ("seed", "out"):
        known = ", ".join(f.name for f in dataclasses.fields(cls))
        raise ConfigError(f"{where}: [{section}] has no option {name!r}; its options are {known}"
                          " (seed and out are given to `bps run`).")
    hint, flag = hints[name], f"{section}.{name}"
    if typing.get_origin(hint) is typing.Literal:
        choices = typing.get_args(hint)
        if value not in choices:
            raise ConfigError(f"{where}: {flag} must be one of {', '.join(map(repr, choices))}, "
                              f"got {value!r}.")
        return value
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    default = f.default_factory() if f.default is dataclasses.MISSING else f.default  # type: ignore[misc,operator]
    if isinstance(default, dict):
        if not isinstance(value, dict):
            raise ConfigError(f"{where}: {flag} must be a table, got {value!r}.")
        return value
    if isinstance(default, tuple):
        if not isinstance(value, list) or len(value) != len(default):
            raise ConfigError(f"{where}: {flag} must be an array of {len(default)} numbers, "
                              f"got {value!r}.")
        return tuple(float(v) for v in value)
    if isinstance(default, bool) != isinstance(value, bool) or (
            isinstance(default, int | float) and not isinstance(value, int | float)) or (
            isinstance(default, int) and not isinstance(default, bool)
            and not isinstance(value, int)) or (
            isinstance(default, str) and not isinstance(value, str)):
        raise ConfigError(f"{where}: {flag} must be a {type(default).__name__} like its default "
                          f"{default!r}, got {value!r}.")
    return float(value) if isinstance(default, float) else value
