"""Options an earlier BPS had and this one does not.

A run folder's config.json is its run's whole recipe. One written before an option was removed
still names it. Set to the value it had unless a run changed it, the option changes nothing
here, and the folder is read and run as if it were absent. Set to another value, the folder
describes a run this BPS cannot play: `bps show` and `bps report` still read it (the option is
dropped), and `bps resume` and `bps rerun` refuse it, naming the BPS that made it.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, NamedTuple

from bps.errors import ConfigError
from bps.option_ranges import flag


class RemovedOption(NamedTuple):
    default: Any
    """Its value unless a run set it: what this BPS still does."""
    removed_in: str
    """The first release without it."""
    last_release: str
    """The last release with it."""


REMOVED: dict[str, RemovedOption] = {
    "abs.reset_grace": RemovedOption(0, "0.2.0", "0.1.0"),
    "abs.td_samples_per_transition": RemovedOption(0.0, "0.2.0", "0.1.0"),
}
"""`section.field` of each removed option."""


def changed_removed_options(config: dict[str, Any]) -> dict[str, Any]:
    """The removed options that `config` (config.json's "config") sets to another value than
    their default, with those values."""
    changed = {}
    for key, option in REMOVED.items():
        section, name = key.split(".")
        values = config.get(section)
        if isinstance(values, dict) and name in values and values[name] != option.default:
            changed[key] = values[name]
    return changed


def check_repeatable(payload: dict[str, Any], path: Path) -> None:
    """Raise ConfigError if the config.json `payload` (read from `path`) sets a removed option
    to another value than its default: this BPS cannot play that run."""
    from bps import __version__

    changed = changed_removed_options(payload["config"])
    if not changed:
        return
    option = REMOVED[next(iter(changed))]
    settings = " and ".join(f"{key} ({flag(*key.split('.'))}) to {value!r}"
                            for key, value in changed.items())
    versions, source = payload.get("versions"), payload.get("source")
    made_by = versions.get("bps") if isinstance(versions, dict) else None
    commit = source.get("commit") if isinstance(source, dict) else None
    maker = (f"BPS {made_by}{f' at commit {str(commit)[:12]}' if commit else ''}" if made_by
             else f"BPS {option.last_release} or earlier")
    raise ConfigError(
        f"{path} sets {settings}, which BPS {option.removed_in} removed, so this BPS "
        f"{__version__} cannot repeat that run: resume or rerun it with the BPS that made it, "
        f"{maker} (the last release with {'it' if len(changed) == 1 else 'them'} is "
        f"{option.last_release}: `pip install bps=={option.last_release}`).")
