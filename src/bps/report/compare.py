"""Two runs of one configuration, record by record: did they compute the same numbers?

Used by `bps rerun` (a run repeated from its folder) and by `benchmarks/same_numbers.py` (one
command on two versions of the code). Timings never compare; `learning=True` also leaves out
the measurement of the candidates, which a re-evaluation schedule may change without changing
a step.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any, NamedTuple

MEASUREMENT = frozenset({"best_return", "best_objective", "eval_episodes", "eval/candidates",
                         "eval/episodes", "critics/test_r2", "gp/test_r2"})
"""Keys of the measurement, not of learning."""


class Comparison(NamedTuple):
    """Records compared, the first one that differs (None: none), and the keys that only one
    of the runs wrote (old's, new's), which were not compared."""

    records: tuple[int, int]
    first_difference: int | None
    only_old: list[str]
    only_new: list[str]
    key: str | None = None
    """A key that differs in the first differing record."""

    @property
    def identical(self) -> bool:
        return self.first_difference is None and self.records[0] == self.records[1]

    def describe(self) -> str:
        if self.identical:
            return f"identical metrics over {self.records[0]} iterations"
        at = self.first_difference if self.first_difference is not None else min(self.records)
        where = f" ({self.key})" if self.key else ""
        return (f"DIFFERENT: {self.records[0]} vs {self.records[1]} iterations; first difference "
                f"at iteration {at}{where}")


def compare(old: list[dict[str, Any]], new: list[dict[str, Any]], learning: bool = False,
            ignore: Iterable[str] = ()) -> Comparison:
    """Compare every metric but the timings of two runs' records, in order."""
    ignored = set(ignore) | (MEASUREMENT if learning else set())
    keys_old, keys_new = ({k for m in rows for k in m} for rows in (old, new))
    shared = (keys_old & keys_new) - ignored
    only_old, only_new = sorted(keys_old - keys_new), sorted(keys_new - keys_old)
    for a, b in zip(old, new, strict=False):
        differing = sorted(k for k in shared if not k.startswith("time/") and a.get(k) != b.get(k))
        if differing:
            return Comparison((len(old), len(new)), a.get("iteration", 0), only_old, only_new,
                              differing[0])
    return Comparison((len(old), len(new)), None, only_old, only_new)


def seconds_by_part(rows: list[dict[str, Any]]) -> dict[str, float]:
    """The run's seconds per `time/` part, summed over its records (elapsed left out)."""
    parts = sorted({k for m in rows for k in m if k.startswith("time/") and k != "time/elapsed"})
    return {k[5:]: sum(m.get(k, 0.0) for m in rows) for k in parts}
