"""Runs of one method reported under another name (`bps report --same-as OLD=NEW`), only where
they are that method: the configuration a run stored is NEW's on its task, field by field, apart
from the method's name and what does not change a run's numbers (`UNCOMPARED`).

A preset is often measured under one name and later given another, or a run was made as a
preset plus flags that a later preset names (`abs-critic-v6 --bo.take-back 2` is
`abs-critic-v8`); reporting them together then needs no copied or edited run folder."""

from __future__ import annotations

from typing import Any

from bps.config import differences
from bps.errors import BPSError
from bps.report.curves import RunData
from bps.run.records import read_config

UNCOMPARED = ("method", "task", *(f"run.{name}" for name in (
    "seed", "episodes", "out", "workers", "checkpoint_every", "tensorboard")))
"""Fields left out of the comparison: the method's name and the task (the report's rows), which
seed and budget (the report shows them), where the run was written, and settings that leave its
numbers as they are (workers and checkpoints are tested to; TensorBoard only writes a copy of
the metrics)."""


def parse_same_as(pairs: tuple[str, ...] | list[str]) -> dict[str, str]:
    """{OLD: NEW} from "OLD=NEW" strings, with an error that shows the form on anything else."""
    names: dict[str, str] = {}
    for pair in pairs:
        old, sep, new = pair.partition("=")
        if not sep or not old or not new or "=" in new:
            raise BPSError(f"--same-as takes OLD=NEW, two method names, e.g. "
                           f"`--same-as abs-critic-v6=abs-critic-v8`; got {pair!r}.")
        if old in names and names[old] != new:
            raise BPSError(f"--same-as names {old!r} twice, as {names[old]!r} and {new!r}; "
                           "give each old name one new one.")
        names[old] = new
    return names


def report_as(runs: list[RunData], names: dict[str, str]) -> list[RunData]:
    """`runs` with every run of a method in `names` renamed to its new name, each after checking
    that its stored configuration is the new method's on its task."""
    from bps.configure import make_config

    if not names:
        return runs
    absent = sorted(set(names) - {r.method for r in runs})
    if absent:
        raise BPSError(f"--same-as: no run of {', '.join(map(repr, absent))} among the folders "
                       f"(their methods: {', '.join(sorted({r.method for r in runs}))}).")
    out = []
    for run in runs:
        new = names.get(run.method)
        if new is None:
            out.append(run)
            continue
        stored = read_config(run.folder)
        try:
            expected: Any = make_config(new, stored.task)
        except BPSError as e:
            raise BPSError(f"--same-as {run.method}={new}: cannot make {new}'s configuration "
                           f"for {run.folder} (task {stored.task!r}): {e}") from None
        diff = differences(stored, expected, ignore=UNCOMPARED)
        if diff:
            shown = "; ".join(diff[:5]) + (f"; and {len(diff) - 5} more" if len(diff) > 5 else "")
            raise BPSError(f"{run.folder} ({run.method}) is not {new} on {stored.task}: it "
                           f"differs in {shown} (stored vs {new}'s). Report it under its own "
                           "name, or name the method it is.")
        out.append(run._replace(method=new))
    seen: dict[tuple[str, str, int], RunData] = {}
    for run in out:
        key = (run.method, run.task, run.seed)
        if key in seen:
            raise BPSError(f"--same-as gives {run.method} two runs of seed {run.seed} on "
                           f"{run.task}: {seen[key].folder} and {run.folder}. With one "
                           "configuration they are the same run played twice, which would "
                           "count it twice; report one of them.")
        seen[key] = run
    return out
