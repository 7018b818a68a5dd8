"""The ask/tell contract every method follows; the runner owns the loop around it."""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import NamedTuple

import numpy as np

from bps.config import Config
from bps.envs.make import EnvSpec
from bps.envs.rollout import Episode
from bps.policies.linear import LinearPolicy
from bps.policies.normalizer import Normalizer
from bps.policies.saved import Policy
from bps.policies.shape import PolicyShape
from bps.state import State, array, check_keys, instance, load_rng_state, normalizer, rng_state

Metrics = dict[str, float]


CENTER = "center"
"""The role of a request that plays the current center: the runner re-evaluates the center as
such, and every other request's policies as candidates for the best so far."""
RECHECK = "recheck"
"""The role of a request that plays the last kept center again (--bo.take-back-recheck): a
center too, which the iteration may go on from."""
SELF_PLAYED = "self-played"
"""The role of a request whose learning episodes the method plays itself, learning within them
(deep RL): the runner calls `play` with `episodes`, or what is left of the budget if that is
less, instead of playing `policies` (none), and the method's center after `tell` is the
iteration's center."""


class Request(NamedTuple):
    """Play each policy `episodes` times. `role` names what they are (CENTER, RECHECK,
    "query", "design", "directions"); after `ends_iteration` requests, `tell` closes the iteration."""

    policies: list[LinearPolicy]
    episodes: int
    role: str
    ends_iteration: bool

    @property
    def plays_center(self) -> bool:
        """What the request plays gives the center the iteration goes on from (the runner
        re-evaluates it as the center, not as a candidate)."""
        return self.role in (CENTER, RECHECK, SELF_PLAYED)


class Played(NamedTuple):
    """The learning episodes a method played itself (SELF_PLAYED), in order, and the seconds
    its environment spent stepping them."""

    episodes: list[Episode]
    simulation: float


class Method(ABC):
    """A policy-search method as an ask/tell object with explicit state (`state_dict`).

    `tell` returns the iteration's flat metrics when the request ended an iteration,
    else an empty dict. It never prints.
    """

    name = "method"
    STATE_KEYS: tuple[str, ...] = ("rng", "iteration", "theta", "normalizer")
    """The keys of `state_dict` that this class adds (subclasses add theirs)."""

    def __init__(self, config: Config, spec: EnvSpec, seed: int) -> None:
        self.config, self.spec = config, spec
        self.shape = PolicyShape(spec.obs_dim, spec.act_dim, config.policy.hidden)
        """θ's layout; `shape.dim` is d."""
        self.rng = np.random.default_rng(np.random.SeedSequence(entropy=seed, spawn_key=(99,)))
        self.iteration = 0
        self.theta = self.shape.initial(seed)  # θ₀ (0 for the linear policy), unless start_at
        self.normalizer = Normalizer.identity(spec.obs_dim)

    def start_at(self, policy: LinearPolicy) -> None:
        """Start from `policy` instead of θ₀: its θ and its normalizer (which the method
        goes on updating where it updates one). Only before the first `ask`."""
        assert self.iteration == 0, "a warm start is given before the first iteration"
        self.theta = np.array(policy.theta, dtype=np.float64)
        self.normalizer = policy.normalizer

    def policy(self, theta: np.ndarray) -> LinearPolicy:
        """The policy with parameters θ and the current (frozen) normalizer."""
        return LinearPolicy(np.asarray(theta, dtype=np.float64), self.normalizer,
                            self.spec.action_low, self.spec.action_high, self.config.policy.squash,
                            self.shape.hidden)

    @property
    def center(self) -> Policy:
        """The current center policy: what a user would deploy."""
        return self.policy(self.theta)

    # --- state -----------------------------------------------------------------------------
    def state_keys(self) -> list[str]:
        """The keys of `state_dict`: every class's STATE_KEYS, the base class's first."""
        return [k for cls in reversed(type(self).__mro__) for k in vars(cls).get("STATE_KEYS", ())]

    def state_dict(self) -> State:
        """What the method has learned and drawn so far, as plain values (`bps.state`); the
        configuration and the environment's dimensions are not in it (the method is built from
        them). Arrays are the method's own, not copies."""
        return {"rng": rng_state(self.rng), "iteration": self.iteration, "theta": self.theta,
                "normalizer": self.normalizer}

    def load_state_dict(self, state: State) -> None:
        """Restore `state_dict`'s state on a method built from the same configuration;
        CheckpointError (naming the part) if it is not one."""
        self._restore(check_keys(state, self.state_keys(), f"the method {self.name}"))

    def _restore(self, state: State) -> None:
        """Take each class's part of a checked `state` (subclasses restore theirs and call this)."""
        load_rng_state(self.rng, state["rng"], "rng")
        self.iteration = instance(state["iteration"], int, "iteration")
        self.theta = array(state["theta"], (self.shape.dim,), "theta")
        self.normalizer = normalizer(state["normalizer"], self.spec.obs_dim, "normalizer")

    @abstractmethod
    def ask(self) -> Request: ...

    def upcoming_episodes(self) -> int | None:
        """The learning episodes the next `ask` will request, known without drawing it (None:
        not known). The runner then ends a run at its budget before drawing a request it
        cannot pay for, so that the run can later be given more episodes and go on exactly."""
        return None

    def shares_center_seeds(self, request: Request) -> bool:
        """Whether `request`'s episodes replay the reset seeds of the iteration's center
        (its first request) instead of seeds of their own: common random numbers."""
        return False

    @abstractmethod
    def tell(self, episodes: list[list[Episode]]) -> Metrics: ...

    def play(self, episodes: int) -> Played:
        """Play `episodes` learning episodes and learn within them: the SELF_PLAYED requests
        of a method that runs its own environment (deep RL). `tell` then gets them as one
        group."""
        raise NotImplementedError(f"{self.name} plays no episodes itself: it asks for none "
                                  f"with the role {SELF_PLAYED!r}")

    def time_so_far(self) -> Metrics:
        """The `time/...` seconds of the iteration in progress (the runner logs them when the
        budget ends an iteration part way)."""
        return {}


def mean_objective(episodes: list[Episode]) -> float:
    return float(np.mean([e.objective for e in episodes]))


def visited_states(groups: list[list[Episode]]) -> np.ndarray:
    """All visited (raw) states of learning episodes, `b x o`."""
    return np.concatenate([e.transitions.observations for g in groups for e in g
                           if e.transitions is not None])
