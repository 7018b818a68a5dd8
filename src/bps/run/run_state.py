"""What a run has done besides its method's state: the runner's counters, best-so-far, the
candidates of the iteration under way and the iteration still being re-evaluated, with the
state dicts a checkpoint stores them as."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from bps.envs.evaluator import EvalJob
from bps.errors import CheckpointError
from bps.methods.base import Method
from bps.policies.saved import Policy
from bps.run.reevaluation import Estimate
from bps.state import State, check_keys, instance, policy

Record = dict[str, Any]


@dataclass
class RunState:
    """Everything besides the method that a resumed run needs to continue exactly."""

    method: Method
    episodes: int = 0
    env_steps: int = 0
    """Environment steps of the learning episodes (not of the re-evaluations)."""
    eval_episodes: int = 0
    records: int = 0
    center: Policy | None = None
    candidates: list[Policy] = field(default_factory=list)
    estimates: list[Estimate] = field(default_factory=list)
    """The learning episodes' mean (return, objective) of each candidate."""
    policies_asked: int = 0
    best_return: float = -np.inf
    best_objective: float = -np.inf
    best_policy: Policy | None = None
    times: dict[str, float] = field(default_factory=dict)
    elapsed: float = 0.0
    finished: bool = False
    closing: Closing | None = None
    """The iteration whose re-evaluation is being played (its record is not written yet)."""
    noise: list[tuple[float, float]] = field(default_factory=list)
    """Variances (return, objective) of the recent fresh groups: σ̂ of the screen."""

    def add_time(self, key: str, seconds: float) -> None:
        """Count `seconds` in the `key` time (`time/…`) of the iteration under way."""
        self.times[key] = self.times.get(key, 0.0) + seconds

    def state_dict(self) -> State:
        """The method's state and the runner's (all but `records`, which the checkpoint keeps
        with the metrics.jsonl prefix it counts)."""
        kept = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name not in ("method", "records", "closing")}
        return {"method": self.method.state_dict(), **kept,
                "closing": None if self.closing is None else self.closing.state_dict()}

    @classmethod
    def from_state_dict(cls, state: State, method: Method, records: int) -> RunState:
        """The run state `state_dict` gave, around `method` (built from the run's configuration),
        after `records` logged records."""
        names = [f.name for f in dataclasses.fields(cls) if f.name != "records"]
        s = check_keys(state, names, "the run")
        for name in ("episodes", "env_steps", "eval_episodes", "policies_asked"):
            instance(s[name], int, name)
        for name in ("best_return", "best_objective", "elapsed"):
            instance(s[name], float, name)
        instance(s["finished"], bool, "finished")
        for name in ("center", "best_policy"):
            if s[name] is not None:
                policy(s[name], method.shape, name)
        for i, p in enumerate(instance(s["candidates"], list, "candidates")):
            policy(p, method.shape, f"candidates[{i}]")
        _estimates(s["estimates"], "estimates")
        times = instance(s["times"], dict, "times")
        for key, value in times.items():
            instance(value, float, f"times[{key!r}]")
        s["noise"] = _noise(s["noise"])
        method.load_state_dict(s["method"])
        closing = None if s["closing"] is None else Closing.from_state_dict(s["closing"], method)
        kept = {k: v for k, v in s.items() if k not in ("method", "closing")}
        return cls(method=method, records=records, closing=closing, **kept)


@dataclass
class Closing:
    """An iteration whose re-evaluation is still being played: its record waits for it. A
    checkpoint holds it (the jobs carry their seeds), and a resumed run plays it again."""

    head: Record
    """iteration, episodes, env_steps: what goes before the best-so-far."""
    metrics: Record
    times: Record
    candidates: list[Policy]
    """The center, then every query."""
    estimates: list[Estimate]
    """The queries' learning estimates."""
    played: list[int]
    """The candidates that `jobs` play (the first round)."""
    jobs: list[EvalJob]

    def state_dict(self) -> State:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @classmethod
    def from_state_dict(cls, state: State, method: Method) -> Closing:
        s = check_keys(state, [f.name for f in dataclasses.fields(cls)], "the closing")
        for name in ("head", "metrics", "times"):
            instance(s[name], dict, f"closing.{name}")
        candidates = instance(s["candidates"], list, "closing.candidates")
        for i, p in enumerate(candidates):
            policy(p, method.shape, f"closing.candidates[{i}]")
        _estimates(s["estimates"], "closing.estimates")
        for i, index in enumerate(instance(s["played"], list, "closing.played")):
            if not 0 <= instance(index, int, f"closing.played[{i}]") < len(candidates):
                raise CheckpointError(f"closing.played[{i}] is {index}, expected an index "
                                      f"below {len(candidates)}")
        jobs = instance(s["jobs"], list, "closing.jobs")
        if len(jobs) != len(s["played"]):
            raise CheckpointError(f"the closing holds {len(jobs)} jobs for "
                                  f"{len(s['played'])} played candidates")
        for i, job in enumerate(jobs):
            instance(job, EvalJob, f"closing.jobs[{i}]")
            policy(job.policy, method.shape, f"closing.jobs[{i}].policy")
        return cls(**s)


def _estimates(value: Any, owner: str) -> list[Estimate]:
    for i, e in enumerate(instance(value, list, owner)):
        instance(e, Estimate, f"{owner}[{i}]")
    return value  # type: ignore[no-any-return]


def _noise(value: Any) -> list[tuple[float, float]]:
    for i, pair in enumerate(instance(value, list, "noise")):
        if not isinstance(pair, tuple) or len(pair) != 2 \
                or not all(isinstance(v, float) for v in pair):
            raise CheckpointError(f"noise[{i}] is {pair!r}, expected two variances")
    return value  # type: ignore[no-any-return]
