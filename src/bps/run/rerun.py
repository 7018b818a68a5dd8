"""`bps rerun RUN_DIR`: the run in a folder repeated from that folder alone, and checked.

The stored `config.json` is the whole recipe: method, task, every option and the seed. The
rerun plays it into a new folder and compares its records with the stored ones
(`bps.report.compare`), up to the shorter of the two (a rerun of an unfinished run, or with a
smaller `--episodes`, checks the iterations both have).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from bps.config import Config
from bps.errors import ConfigError
from bps.report.compare import Comparison, compare
from bps.run.records import read_metrics


def rerun_config(folder: Path, out: Path | None, trust_env_entry_point: bool = False,
                 episodes: int | None = None, workers: int | None = None) -> Config:
    """The stored configuration of `folder`, to be played into `out` (default: FOLDER-rerun)."""
    from bps.run.folder import resume_config

    stored = resume_config(folder, trust_env_entry_point)
    target = out if out is not None else folder.with_name(folder.name + "-rerun")
    if target.resolve() == folder.resolve():
        raise ConfigError(f"--out {target} is the run being repeated; give another folder.")
    run = dataclasses.replace(stored.run, out=target)
    if episodes is not None:
        run = dataclasses.replace(run, episodes=episodes)
    if workers is not None:
        run = dataclasses.replace(run, workers=workers)
    return stored.replace(run=run)


def check(original: Path, repeat: Path) -> Comparison:
    """The repeat's records against the original's, over the iterations both wrote."""
    old, new = read_metrics(original), read_metrics(repeat)
    n = min(len(old), len(new))
    return compare(old[:n], new[:n])
